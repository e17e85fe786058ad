"""In the Image Editor's header, while it shows one of our check images: for Show Detection the
previous and next photo and which photo this is; for the quality maps, a switch between them."""
from __future__ import annotations

import bpy

from ..image_window import CHECK_KEY


def draw_header(self, context) -> None:
    image = getattr(context.space_data, "image", None)
    kind = image.get(CHECK_KEY) if image is not None else None
    if kind == "detection":
        settings = context.scene.zhang_calib
        row = self.layout.row(align=True)
        row.operator("zhangcalib.show_detection", text="Previous", icon="TRIA_LEFT").step = -1
        row.operator("zhangcalib.show_detection", text="Next", icon="TRIA_RIGHT").step = 1
        index = settings.photos_index
        if 0 <= index < len(settings.photos):
            photo = settings.photos[index]
            name = photo.view_name or bpy.path.basename(photo.filepath)
            self.layout.label(text=f"{name} ({index + 1} of {len(settings.photos)})")
    elif kind == "quality":
        row = self.layout.row(align=True)
        for figure, label in (("COVERAGE", "Coverage"), ("UNCERTAINTY", "Uncertainty")):
            row.operator("zhangcalib.show_quality", text=label, depress=image.name.endswith(label.lower())).figure = figure


CLASSES = ()


def register_extra() -> None:
    bpy.types.IMAGE_HT_header.append(draw_header)


def unregister_extra() -> None:
    bpy.types.IMAGE_HT_header.remove(draw_header)
