"""Config composition and validation shared by every stage (docs/design.md#package-layout).

All parameters live in the Hydra configs under ``conf/``. The package has one module a job:

- :mod:`~giwt.config.base`: where ``conf/`` is, the value tables and small lookups (a leaf);
- :mod:`~giwt.config.compose`: :func:`compose_cfg` and :func:`validate_cfg`;
- :mod:`~giwt.config.checks` and :mod:`~giwt.config.stage_checks`: one check a section;
- :mod:`~giwt.config.digest`: the keys each rule reads, and their rerun digest.

The public names are re-exported here; modules that the checks themselves call import
from :mod:`giwt.config.base` or :mod:`giwt.config.digest`, so that no import cycle forms.
"""

from giwt.config.base import (
    ARENA_SCENE_SECTIONS,
    BETA_VARIANTS,
    BOOKKEEPING_SECTIONS,
    CONF_DIR,
    KEYPOINTS,
    LIDAR_BACKENDS,
    MAP_TYPES,
    SPLIT_BY,
    TASKS,
    TRAIN_BATCHING,
    TRAIN_DEVICES,
    TRAIN_PRECISIONS,
    ConfigError,
    available,
    available_profiles,
    data_tag,
    dataset_spec,
    eval_maps,
    fov_tag,
    model_conf_value,
    parse_data_tag,
    seed_everything,
)
from giwt.config.checks import (
    SECTION_CHECKS,
    check_arena_cfg,
    section_check,
    validate_keypoints_cfg,
)
from giwt.config.compose import compose_cfg, default_cfg, script_config, validate_cfg
from giwt.config.digest import config_digest, declared_reads, reads
from giwt.config.stage_checks import (
    check_device_name,
    check_precision_name,
    check_trainer_switches,
)

__all__ = [
    "ARENA_SCENE_SECTIONS",
    "BETA_VARIANTS",
    "BOOKKEEPING_SECTIONS",
    "CONF_DIR",
    "KEYPOINTS",
    "LIDAR_BACKENDS",
    "MAP_TYPES",
    "SECTION_CHECKS",
    "SPLIT_BY",
    "TASKS",
    "TRAIN_BATCHING",
    "TRAIN_DEVICES",
    "TRAIN_PRECISIONS",
    "ConfigError",
    "available",
    "available_profiles",
    "check_arena_cfg",
    "check_device_name",
    "check_precision_name",
    "check_trainer_switches",
    "compose_cfg",
    "config_digest",
    "data_tag",
    "dataset_spec",
    "declared_reads",
    "default_cfg",
    "eval_maps",
    "fov_tag",
    "model_conf_value",
    "parse_data_tag",
    "reads",
    "script_config",
    "section_check",
    "seed_everything",
    "validate_cfg",
    "validate_keypoints_cfg",
]
