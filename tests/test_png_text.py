"""The PNG carries its title and figures as PNG text chunks (Title, Description), read back
with Pillow, an independent reader, and equal to what the picture's title shows."""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from mavplan.cli import main
from mavplan.mission.files import read_mission_file
from mavplan.views.build import view_of_mission

ROOT = Path(__file__).resolve().parent.parent


def test_the_png_of_a_plan_says_its_title_and_figures_in_text_chunks(tmp_path):
    out = tmp_path / "out"
    assert main(["plan", str(ROOT / "missions" / "paper-case-1.yaml"), "-o", str(out),
                 "--formats", "plan,png"]) == 0  # fmt: skip
    with Image.open(out / "paper-case-1.png") as picture:
        chunks = dict(picture.text)
    assert chunks["Software"] == "mavplan"
    assert chunks["Title"].startswith("paper-case-1")
    assert "km" in chunks["Description"] or " m" in chunks["Description"]


def test_show_writes_the_same_chunks_as_the_view_it_draws(tmp_path):
    plan = ROOT / "tests" / "fixtures" / "missions" / "px4_quad_land.plan"
    assert main(["show", str(plan), "-o", str(tmp_path / "m.png")]) == 0
    view = view_of_mission(read_mission_file(plan), plan.name)
    with Image.open(tmp_path / "m.png") as picture:
        assert picture.text["Title"] == view.title
        assert picture.text["Description"] == view.subtitle
