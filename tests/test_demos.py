"""Each stage's main() demo runs on its tiny hard-coded scene with plotting off."""

from giwt.data.demo import main as data_main
from giwt.world.demo import main as world_main


def test_world_demo():
    out = world_main(show=False)
    assert set(out) == {"A", "B", "C"} and all(0 < v["occupied_share"] < 1 for v in out.values())


def test_data_demo():
    out = data_main(show=False)
    assert out["graphs"] == out["left"] + out["right"] and out["graphs"] > 0
