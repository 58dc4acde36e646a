"""Config composition (STYLE 7): every group composes, bad values are refused by name."""

from __future__ import annotations

from pathlib import Path

import pytest

from giwt.config import CONF_DIR, ConfigError, compose_cfg


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (Path(CONF_DIR) / group).glob("*.yaml"))


class TestCompose:
    """Each option of each group composes and validates."""

    @pytest.mark.parametrize("profile", ["tiny", "quick", "paper"])
    def test_profiles(self, profile):
        """Profiles scale the sizes: tiny < quick <= paper."""
        cfg = compose_cfg([f"profile={profile}"])
        assert cfg.profile == profile

    def test_profile_sizes_ordered(self):
        """The tiny profile is smaller than quick, which is smaller than paper."""
        sizes = [compose_cfg([f"profile={p}"]).data.scenes for p in ("tiny", "quick", "paper")]
        assert sizes[0] < sizes[1] < sizes[2]

    @pytest.mark.parametrize("group", ["data", "model"])
    def test_group_options(self, group):
        """Every option of the data and model groups composes."""
        for option in _options(group):
            if option == "default":
                continue
            cfg = compose_cfg([f"{group}={option}"])
            assert cfg[group].name == option

    def test_pools(self):
        """task1/task2 pool the three map types of one task (SPEC 6)."""
        assert list(compose_cfg(["data=task1"]).data.datasets) == ["ds1", "ds2", "ds3"]
        assert list(compose_cfg(["data=task2"]).data.datasets) == ["ds4", "ds5", "ds6"]

    def test_experiments(self):
        """Each experiment file composes."""
        for option in _options("experiment"):
            compose_cfg([f"+experiment={option}"])


class TestValidation:
    """Invalid values are caught at config time, naming field and value."""

    @pytest.mark.parametrize("override, field", [
        ("sensor.beams=4", "sensor.beams"),
        ("robot.radius=-0.2", "robot.radius"),
        ("robot.r_protect=-1", "robot.r_protect"),
        ("sensor.r_fov=0", "sensor.r_fov"),
        ("data.splits=[3,1,2]", "data.splits"),
        ("data.splits=[2,2,1,0]", "data.splits"),
        ("data.catalog.ds1.map_type=Z", "data.catalog.ds1.map_type"),
        ("world.cylinder_size=area", "world.cylinder_size"),
        ("model.beta=cubic", "model.beta"),
        ("data.datasets=[ds9]", "data.datasets"),
    ])
    def test_bad_value(self, override, field):
        """The error names the field."""
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            compose_cfg([override])

    def test_unknown_profile(self):
        """An unknown profile lists the known ones."""
        with pytest.raises(ConfigError, match="unknown profile 'huge'.*quick"):
            compose_cfg(["profile=huge"])

    def test_unknown_group_option(self):
        """An unknown group option (model=foo) is a ConfigError, not a Hydra traceback."""
        with pytest.raises(ConfigError, match="model=foo"):
            compose_cfg(["model=foo"])
