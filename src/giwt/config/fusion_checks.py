"""Config checks of the fusion study (``conf/fusion``, the ``fusion`` target): every part's
models, datasets and sizes (registered with :func:`giwt.config.checks.section_check`).
"""

from __future__ import annotations

from omegaconf import DictConfig

from giwt.config.checks import require, require_known, section_check


@section_check("fusion")
def _check_fusion(cfg: DictConfig) -> None:
    from giwt.config.base import FUSION_BASELINE, FUSION_UNKNOWN
    from giwt.registry import model_names

    f = cfg.fusion
    unknown = f.oracle.unknown
    require(
        unknown in FUSION_UNKNOWN,
        "fusion.oracle.unknown",
        unknown,
        f"must be one of {FUSION_UNKNOWN}",
    )
    for block in ("split_protocol", "rcom", "baselines", "cylinders"):
        require_known(f[block].models, model_names(), f"fusion.{block}.models", "model")
    _check_rcom(cfg)
    _check_split_protocol(cfg)
    _check_baselines(cfg)
    cyl = f.cylinders
    require(
        FUSION_BASELINE in cyl.models and len(cyl.models) >= 2,
        "fusion.cylinders.models",
        list(cyl.models),
        f"must hold {FUSION_BASELINE} (the baseline) and a model to compare with it",
    )
    require_known(cyl.datasets, cfg.data.catalog, "fusion.cylinders.datasets", "dataset")
    policies = list(f.leave_rule.policies)
    require(
        bool(policies)
        and len(policies) == len(set(policies))
        and all(p in cfg.eval.policies for p in policies),
        "fusion.leave_rule.policies",
        policies,
        f"must list policies once each, each one of eval.policies {list(cfg.eval.policies)}",
    )
    require_known(
        f.split_protocol.datasets, cfg.data.catalog, "fusion.split_protocol.datasets", "dataset"
    )
    _check_plumbing(cfg)
    knn = f.features.knn
    require(
        isinstance(knn, int) and not isinstance(knn, bool) and 1 <= knn < cfg.report.tsne_samples,
        "fusion.features.knn",
        knn,
        "must be a whole number of neighbours >= 1, below report.tsne_samples (the points)",
    )


def _check_baselines(cfg: DictConfig) -> None:
    """The fusion baselines: models other than CNN (their common baseline) and Table I's
    datasets, each listed once."""
    from giwt.config.base import FUSION_BASELINE

    b = cfg.fusion.baselines
    models = list(b.models)
    require(
        len(models) == len(set(models)) and FUSION_BASELINE not in models,
        "fusion.baselines.models",
        models,
        f"must list models once each, without {FUSION_BASELINE} (their paired baseline)",
    )
    if b.datasets is None:
        return
    datasets = list(b.datasets)
    require(
        bool(datasets) and len(datasets) == len(set(datasets)),
        "fusion.baselines.datasets",
        datasets,
        "must be null (every dataset) or a non-empty list, each dataset once",
    )
    require_known(datasets, cfg.data.catalog, "fusion.baselines.datasets", "dataset")


def _check_rcom(cfg: DictConfig) -> None:
    """The communication-radius sweep needs its baseline and a model to compare with it,
    radii > 0 whose data tags differ, known pools and an epoch budget."""
    from giwt.config.base import FUSION_BASELINE as BASELINE
    from giwt.config.base import data_tag

    rc = cfg.fusion.rcom
    models = list(rc.models)
    require(
        BASELINE in models and len(set(models) - {BASELINE}) >= 1,
        "fusion.rcom.models",
        models,
        f"must include {BASELINE!r}, the baseline of the gains, and a model to compare",
    )
    radii = list(rc.radii)
    require(
        len(radii) >= 1 and all(r > 0 and abs(r * 100 - round(r * 100)) < 1e-6 for r in radii),
        "fusion.rcom.radii",
        radii,
        "must be a non-empty list of radii > 0 [m] in whole centimetres",
    )
    tags = {data_tag(cfg.sensor.r_fov, r) for r in radii}
    require(len(tags) == len(radii), "fusion.rcom.radii", radii, "must differ by at least 1 cm")
    require_known(rc.pools, cfg.data.pools, "fusion.rcom.pools", "pool")
    require(rc.max_epochs >= 1, "fusion.rcom.max_epochs", rc.max_epochs, "must be >= 1")


def _check_split_protocol(cfg: DictConfig) -> None:
    """The split-protocol comparison needs a dataset and its baseline among the models (it
    trains with ``trainer.seeds``, the seeds of the Table I runs it compares with)."""
    from giwt.config.base import FUSION_BASELINE as BASELINE

    sp = cfg.fusion.split_protocol
    require(
        len(sp.datasets) >= 1,
        "fusion.split_protocol.datasets",
        list(sp.datasets),
        "must list at least one dataset",
    )
    require(
        BASELINE in sp.models,
        "fusion.split_protocol.models",
        list(sp.models),
        f"must include {BASELINE!r}, the baseline of the paired differences",
    )


def _check_plumbing(cfg: DictConfig) -> None:
    """The plumbing check needs a catalogued dataset, known models, a threshold in (0, 1]
    and a label mark that fits half a local map (docs/design.md#plumbing-check)."""
    from giwt.registry import model_names

    p = cfg.fusion.plumbing
    require(
        p.dataset in cfg.data.catalog,
        "fusion.plumbing.dataset",
        p.dataset,
        f"unknown dataset; known: {list(cfg.data.catalog)}",
    )
    room = (int(cfg.sensor.map_size) - 1) // 2
    require(
        isinstance(p.mark, int) and 1 <= p.mark <= room,
        "fusion.plumbing.mark",
        p.mark,
        f"must be a whole number of cells in [1, {room}] (half a local map)",
    )
    require(len(p.models) >= 1, "fusion.plumbing.models", list(p.models), "must list a model")
    require_known(p.models, model_names(), "fusion.plumbing.models", "model")
    require(0 < p.threshold <= 1, "fusion.plumbing.threshold", p.threshold, "must be in (0, 1]")
    require(p.max_epochs >= 1, "fusion.plumbing.max_epochs", p.max_epochs, "must be >= 1")
