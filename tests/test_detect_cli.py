"""`python -m zhang_calib detect ...`: the table, the observations file, --board and exit codes."""
from pathlib import Path

from zhang_calib.cli import main
from zhang_calib.core.io import load_observations
from zhang_calib.core.patterns import BoardSpec, save_board_json

LEFT = Path(__file__).parent / "data" / "opencv-left"


def test_detect_writes_observations_and_prints_the_table(tmp_path, capsys):
    out = tmp_path / "obs.json"
    code = main(["detect", str(LEFT), "--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm",
                 "-o", str(out), "--cache-dir", str(tmp_path / "cache"), "--workers", "1",
                 "--debug-dir", str(tmp_path / "debug")])
    assert code == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[0].split() == ["name", "status", "points", "reason"]
    assert "left01.jpg  detected      54  54 of 54 points" in printed
    assert "SOURCE.md" not in printed and "pattern found in 12 of 12 photo(s)" in printed
    obs = load_observations(out)
    assert [v.name for v in obs.views][:2] == ["left01.jpg", "left02.jpg"] and len(obs.views) == 12
    assert obs.board.spec == BoardSpec("chessboard", 9, 6, 0.025).to_json()
    assert obs.board.object_points[1, 0] == 0.025
    assert len(list((tmp_path / "debug").iterdir())) == 12


def test_detect_with_board_json(tmp_path, capsys):
    save_board_json(BoardSpec("chessboard", 9, 6, "25mm"), tmp_path / "board.json")
    assert main(["detect", str(LEFT / "left01.jpg"), "--board", str(tmp_path / "board.json"), "-o",
                 str(tmp_path / "o.json"), "--no-cache"]) == 0
    assert main(["detect", str(LEFT / "left01.jpg"), "--board", str(tmp_path / "board.json"), "--rows", "5",
                 "-o", str(tmp_path / "o.json"), "--no-cache"]) == 2
    assert "--rows 5 contradicts" in capsys.readouterr().err


def test_detect_nothing_found_exits_2_with_the_table(tmp_path, capsys):
    code = main(["detect", str(LEFT / "left01.jpg"), "--pattern", "chessboard", "--cols", "7", "--rows", "6",
                 "--square", "25mm", "-o", str(tmp_path / "o.json"), "--no-cache"])
    captured = capsys.readouterr()
    assert code == 2 and "left01.jpg  not detected" in captured.out
    assert "was found in none of the 1 readable photo" in captured.err
    assert not (tmp_path / "o.json").exists()
