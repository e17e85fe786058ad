"""A Sheet as a one-page vector PDF, written by hand (no dependency): rectangles, discs, Helvetica."""
from __future__ import annotations

from .layout import Sheet

PT_PER_MM = 72.0 / 25.4
_K = 0.5522847498  # Bezier handle length for a quarter circle, times the radius


def _n(value: float) -> str:
    return f"{value:.4f}".rstrip("0").rstrip(".") or "0"


def _pdf_string(text: str) -> str:
    safe = text.encode("latin-1", "replace").decode("latin-1")
    return "(" + safe.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)") + ")"


def sheet_to_pdf(sheet: Sheet) -> bytes:
    """PDF bytes; the page (MediaBox) is the paper, in points, and the drawing is in mm inside it."""
    ops = [
        # One user unit = 1 mm, y down, like the layout; text undoes the flip in its own matrix.
        f"{_n(PT_PER_MM)} 0 0 {_n(-PT_PER_MM)} 0 {_n(sheet.height * PT_PER_MM)} cm",
        "0 g",
    ]
    ops += [f"{_n(r.x)} {_n(r.y)} {_n(r.w)} {_n(r.h)} re" for r in sheet.rects]
    if sheet.rects:
        ops.append("f")
    for d in sheet.discs:
        x, y, r, k = d.cx, d.cy, d.r, d.r * _K
        ops += [
            "1 g" if d.white else "0 g",
            f"{_n(x + r)} {_n(y)} m",
            f"{_n(x + r)} {_n(y + k)} {_n(x + k)} {_n(y + r)} {_n(x)} {_n(y + r)} c",
            f"{_n(x - k)} {_n(y + r)} {_n(x - r)} {_n(y + k)} {_n(x - r)} {_n(y)} c",
            f"{_n(x - r)} {_n(y - k)} {_n(x - k)} {_n(y - r)} {_n(x)} {_n(y - r)} c",
            f"{_n(x + k)} {_n(y - r)} {_n(x + r)} {_n(y - k)} {_n(x + r)} {_n(y)} c",
            "f",
        ]
    ops.append("0 g")
    for t in sheet.texts:
        ops.append(f"BT /F1 1 Tf {_n(t.size)} 0 0 {_n(-t.size)} {_n(t.x)} {_n(t.y)} Tm {_pdf_string(t.text)} Tj ET")
    content = "\n".join(ops).encode("latin-1")
    width_pt, height_pt = sheet.width * PT_PER_MM, sheet.height * PT_PER_MM
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        (f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {_n(width_pt)} {_n(height_pt)}] "
         f"/Resources << /Font << /F1 5 0 R >> >> /Contents 4 0 R >>").encode(),
        b"<< /Length " + str(len(content)).encode() + b" >>\nstream\n" + content + b"\nendstream",
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>",
    ]
    # A comment line marks the file as ours, so a later write knows it may replace it (core/files.py).
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n% written by zhang_calib\n")
    offsets = []
    for number, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{number} 0 obj\n".encode() + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode()
    out += b"".join(f"{offset:010d} 00000 n \n".encode() for offset in offsets)
    out += f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n".encode()
    return bytes(out)
