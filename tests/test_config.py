"""Config composition: every group composes, bad values are refused by name."""

from __future__ import annotations

from pathlib import Path

import pytest

from giwt.config import CONF_DIR, ConfigError, compose_cfg


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (Path(CONF_DIR) / group).glob("*.yaml"))


class TestCompose:
    """Each option of each group composes and validates."""

    @pytest.mark.parametrize("profile", ["tiny", "quick", "study", "paper"])
    def test_profiles(self, profile):
        """Every profile of the ladder composes under its own name."""
        cfg = compose_cfg([f"profile={profile}"])
        assert cfg.profile == profile

    def test_profile_sizes_ordered(self):
        """The ladder grows: tiny < quick < study < paper in graphs a dataset, and quick has
        no more seeds or evaluation maps than study.
        """
        cfgs = [compose_cfg([f"profile={p}"]) for p in ("tiny", "quick", "study", "paper")]
        graphs = [c.data.scenes * c.data.snapshots_per_scene for c in cfgs]
        assert graphs == sorted(graphs) and len(set(graphs)) == 4, graphs
        quick, study = cfgs[1], cfgs[2]
        assert len(quick.trainer.seeds) <= len(study.trainer.seeds)
        assert all(quick.eval.maps_per_task[t] <= study.eval.maps_per_task[t] for t in ("I", "II"))

    @pytest.mark.parametrize("group", ["data", "model"])
    def test_group_options(self, group):
        """Every option of the data and model groups composes."""
        for option in _options(group):
            if option == "default":
                continue
            cfg = compose_cfg([f"{group}={option}"])
            assert cfg[group].name == option

    def test_pools(self):
        """task1/task2 pool the three map types of one task.

        See docs/design.md#planner-and-rollouts.
        """
        assert list(compose_cfg(["data=task1"]).data.datasets) == ["ds1", "ds2", "ds3"]
        assert list(compose_cfg(["data=task2"]).data.datasets) == ["ds4", "ds5", "ds6"]

    def test_experiments(self):
        """Each experiment file composes."""
        for option in _options("experiment"):
            compose_cfg([f"+experiment={option}"])


class TestValidation:
    """Invalid values are caught at config time, naming field and value."""

    @pytest.mark.parametrize(
        "override, field",
        [
            ("sensor.beams=4", "sensor.beams"),
            ("logger.defer=maybe", "logger.defer"),
            ("model.feature_dim=0", "model.feature_dim"),
            ("model.mapper_hidden=-1", "model.mapper_hidden"),
            ("model.encoder_channels=[4,8]", "model.encoder_channels"),
            ("trainer.seeds=[1,1]", "trainer.seeds"),
            ("robot.radius=-0.2", "robot.radius"),
            ("robot.r_protect=-1", "robot.r_protect"),
            ("sensor.r_fov=0", "sensor.r_fov"),
            ("data.splits=[3,1,2]", "data.splits"),
            ("data.splits=[2,2,1,0]", "data.splits"),
            ("data.catalog.ds1.map_type=Z", "data.catalog.ds1.map_type"),
            ("world.cylinder_size=area", "world.cylinder_size"),
            ("model.beta=cubic", "model.beta"),
            ("data.datasets=[ds9]", "data.datasets"),
            ("world.wall_thickness=0", "world.wall_thickness"),
            ("task.goal_x=25", "task.goal_x"),
            ("expert.label_path=curvy", "expert.label_path"),
            # the sections the rollouts and training read are checked at compose time
            ("planner.theta_0=120", "planner.theta_0"),
            ("planner.loop_winding=90", "planner.loop_winding"),
            ("planner.v_safe_min=2.0", "planner.v_safe_min"),
            ("planner.goal_fix_tol=0", "planner.goal_fix_tol"),
            ("sim.dt=0.07", "sim.dt"),
            ("sim.max_time=0", "sim.max_time"),
            ("trainer.lr=0", "trainer.lr"),
            ("trainer.device=tpu", "trainer.device"),
            ("trainer.seeds=[]", "trainer.seeds"),
            ("trainer.precision=fp8", "trainer.precision"),
            ("trainer.cuda_batch_size=0", "trainer.cuda_batch_size"),
            ("trainer.batching=edges", "trainer.batching"),
            ("ros.stale_after=0", "ros.stale_after"),
            ("ros.team_topic=team", "ros.team_topic"),
            ("eval.policies=[left,telepathy]", "eval.policies"),
            ("eval.shards=0", "eval.shards"),
            ("eval.maps_per_task=0", "eval.maps_per_task"),
            ("eval.maps_per_task={I:0,II:5}", "eval.maps_per_task.I"),
            ("eval.maps_per_task={I:5,II:2.5}", "eval.maps_per_task.II"),
            ("eval.maps_per_task={I:5,II:5,III:5}", "eval.maps_per_task"),
            ("report.bootstrap=0", "report.bootstrap"),
            ("report.table3_policies=[left,foo]", "report.table3_policies"),
            ("report.trajectory_policies=[left,foo]", "report.trajectory_policies"),
            ("fov.models=[mlp]", "fov.models"),
            ("fov.radii=[0.0]", "fov.radii"),
            ("comm.r_com=0", "comm.r_com"),
            ("comm.r_com=-2.5", "comm.r_com"),
            ("data.split_by=scene", "data.split_by"),
            ("model=sage model.position_input=cells", "model.position_input"),
        ],
    )
    def test_bad_value(self, override, field):
        """The error names the field."""
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            compose_cfg(override.split())

    def test_message_names_value(self):
        """The message names the field and the value that was refused."""
        with pytest.raises(ConfigError, match=r"planner\.theta_0=120.*\(0, 90\)"):
            compose_cfg(["planner.theta_0=120"])

    def test_every_section_checked(self):
        """Every section a job reads has a registered validator (the hook for new ones)."""
        from giwt.config import BOOKKEEPING_SECTIONS, SECTION_CHECKS

        cfg = compose_cfg()
        sections = {k for k in cfg if k not in BOOKKEEPING_SECTIONS and k != "seed"}
        assert sections <= set(SECTION_CHECKS), sections - set(SECTION_CHECKS)

    def test_new_section_hook(self):
        """A section registered with section_check is validated when present."""
        from omegaconf import OmegaConf

        from giwt.config import SECTION_CHECKS, section_check, validate_cfg
        from giwt.config.checks import require

        cfg = OmegaConf.create(OmegaConf.to_container(compose_cfg(), resolve=True))
        cfg.gadget = {"size": -1}

        @section_check("gadget")
        def _gadget(c):
            require(c.gadget.size > 0, "gadget.size", c.gadget.size, "must be > 0")

        try:
            with pytest.raises(ConfigError, match="gadget.size=-1"):
                validate_cfg(cfg)
        finally:
            del SECTION_CHECKS["gadget"]

    def test_model_keys_do_not_leak(self):
        """A model config holds only its network's keys: model=cnn model.beta=none is
        refused naming model.beta, at compose time and when built.
        """
        from giwt.models import build_model_from_cfg

        with pytest.raises(ConfigError, match=r"model\.beta"):
            compose_cfg(["model=cnn", "model.beta=none"])
        cfg = compose_cfg(["model=cnn", "+model.beta=none"])
        with pytest.raises(ValueError, match=r"model\.beta"):
            build_model_from_cfg(cfg.model)

    def test_eval_maps_per_task(self):
        """eval.maps_per_task is one count for both tasks or one per task.

        The shards must not outnumber the maps of the smaller task.
        """
        from giwt.config import eval_maps

        one = compose_cfg(["eval.maps_per_task=7"])
        assert [eval_maps(one, t) for t in ("I", "II")] == [7, 7]
        each = compose_cfg(["eval.maps_per_task={I:9,II:4}", "eval.shards=4"])
        assert [eval_maps(each, t) for t in ("I", "II")] == [9, 4]
        with pytest.raises(ConfigError, match=r"eval\.shards=5.*fewest evaluation maps.*\(4,"):
            compose_cfg(["eval.maps_per_task={I:9,II:4}", "eval.shards=5"])
        # tiny gives one count; a mapping in its place must name both tasks
        with pytest.raises(ConfigError, match=r"eval\.maps_per_task=\{'I': 9\}.*exactly"):
            compose_cfg(["profile=tiny", "eval.maps_per_task={I:9}"])

    def test_unknown_profile(self):
        """An unknown profile lists the known ones."""
        with pytest.raises(ConfigError, match="unknown profile 'huge'.*quick"):
            compose_cfg(["profile=huge"])

    def test_unknown_group_option(self):
        """An unknown group option (model=foo) is a ConfigError, not a Hydra traceback."""
        with pytest.raises(ConfigError, match="model=foo"):
            compose_cfg(["model=foo"])


class TestRegistries:
    """One registry per kind, every copy checked against it."""

    def test_schema_profiles_match_conf(self):
        """The Snakemake schema's profile enum is exactly the files in conf/profile/."""
        import yaml

        from giwt.config import available_profiles

        root = Path(__file__).resolve().parents[1]
        schema = yaml.safe_load((root / "workflow/schemas/config.schema.yaml").read_text())
        assert sorted(schema["properties"]["profile"]["enum"]) == available_profiles()

    def test_policy_table_models_match_conf(self):
        """The model rows of the policy table are exactly the files in conf/model/."""
        from giwt.registry import KINDS, POLICY_TABLE, model_names, snapshot_models

        assert sorted(snapshot_models()) == model_names()
        assert all(p.kind in KINDS for p in POLICY_TABLE)
        assert len({p.name for p in POLICY_TABLE}) == len(POLICY_TABLE)
        assert len({p.colour for p in POLICY_TABLE}) == len(POLICY_TABLE)

    def test_config_lists_name_registered_things(self):
        """eval.policies, report.models and fov.models only name registered ones."""
        from giwt.registry import model_names, policy_names

        cfg = compose_cfg()
        assert set(cfg.eval.policies) <= set(policy_names())
        assert set(cfg.report.models) <= set(model_names())


@pytest.mark.parametrize("overrides", [[], ["profile=tiny"], ["profile=paper"]])
def test_model_conf_value_equals_a_second_compose(overrides, tmp_path, monkeypatch):
    """giwt_best's variant_file read from its model file and resolved against the composed
    config is what composing with model=giwt_best gives (the workflow parses once).
    """
    from giwt.config import model_conf_value

    monkeypatch.setenv("GIWT_ROOT", str(tmp_path))
    cfg = compose_cfg(overrides)
    assert (
        model_conf_value(cfg, "giwt_best", "variant_file")
        == compose_cfg([*overrides, "model=giwt_best"]).model.variant_file
    )
    with pytest.raises(ConfigError, match="does not set 'no_such_key'"):
        model_conf_value(cfg, "giwt_best", "no_such_key")
