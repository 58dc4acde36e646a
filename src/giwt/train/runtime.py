"""Where and how a model runs: the device (``trainer.device``), the autocast precision
(``trainer.precision``), the memory format (``trainer.channels_last``) and the encoder's
lookup stem (``trainer.lookup_stem``), resolved and checked once at start-up with the reason
logged.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import torch
from omegaconf import DictConfig

from giwt.config import ConfigError, check_device_name, check_precision_name, check_trainer_switches

log = logging.getLogger(__name__)


def pick_device(name: str = "auto") -> torch.device:
    """``auto`` takes CUDA when present, else the CPU; ``cuda`` without a GPU is an error."""
    check_device_name(name)
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError(
            "config field trainer.device='cuda': CUDA is not available here "
            "(no GPU or a CPU-only torch build); use trainer.device=auto or cpu"
        )
    return torch.device(name)


def resolve_device(cfg: DictConfig) -> torch.device:
    """The device of ``cfg.trainer.device``: training and the rollout policies run there."""
    return pick_device(str(cfg.trainer.device))


def bf16_support(device: torch.device) -> tuple[bool, str]:
    """Whether ``device`` runs bf16 convolutions natively, and why (for the log)."""
    if device.type == "cuda":
        ok = torch.cuda.is_bf16_supported()
        name = torch.cuda.get_device_name(device)
        return ok, f"{name} {'supports' if ok else 'lacks'} bf16"
    if not torch.backends.mkldnn.is_available():
        return False, "this torch build has no oneDNN (mkldnn) for CPU bf16"
    if not torch.ops.mkldnn._is_mkldnn_bf16_supported():
        return False, "this CPU lacks native bf16 (needs AVX512-BF16 or AMX)"
    amx = getattr(torch.cpu, "_is_amx_tile_supported", lambda: False)()
    return True, f"CPU bf16 via oneDNN ({'AMX' if amx else 'AVX512-BF16'})"


def resolve_precision(name: str, device: torch.device) -> tuple[str, str]:
    """The precision to train in and the reason: ``bf16`` falls back to ``fp32`` with a
    warning where the device lacks bf16; an unknown name is a :class:`ConfigError`.
    """
    check_precision_name(name)
    if name == "fp32":
        return "fp32", "trainer.precision=fp32"
    ok, why = bf16_support(device)
    if not ok:
        log.warning("trainer.precision=bf16 but %s: training in fp32 instead", why)
        return "fp32", f"bf16 requested, {why}: fp32"
    return "bf16", why


@dataclass(frozen=True)
class Runtime:
    """The resolved device, training precision, memory format and encoder stem of one
    training job.
    """

    device: torch.device
    precision: str
    channels_last: bool
    reason: str
    lookup_stem: bool = True

    @property
    def pin_memory(self) -> bool:
        """Pin host batches (CUDA only): copies then overlap with compute."""
        return self.device.type == "cuda"

    def autocast(self, enabled: bool = True):
        """The autocast context of a training step (bf16); fp32 or ``enabled=False``:
        autocast explicitly off, so evaluation inside a training step stays fp32.
        """
        on = enabled and self.precision == "bf16"
        if not on:
            return torch.autocast(self.device.type, enabled=False)
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    def prepare(self, model: torch.nn.Module) -> torch.nn.Module:
        """Move ``model`` to the device and set its encoder's memory format and stem."""
        model = model.to(self.device)
        encoder = getattr(model, "encoder", None)
        if encoder is not None and hasattr(encoder, "set_channels_last"):
            encoder.set_channels_last(self.channels_last)
            encoder.use_lookup_stem = self.lookup_stem
        return model

    def describe(self) -> dict:
        """Plain values for metrics.json and the log."""
        return {
            "device": self.device.type,
            "precision": self.precision,
            "channels_last": self.channels_last,
            "lookup_stem": self.lookup_stem,
            "precision_reason": self.reason,
        }


def resolve_runtime(cfg: DictConfig) -> Runtime:
    """Check ``trainer.device``, ``trainer.precision``, ``trainer.channels_last`` and
    ``trainer.lookup_stem`` and log what the job will use and why.
    """
    device = resolve_device(cfg)
    precision, why = resolve_precision(str(cfg.trainer.precision), device)
    check_trainer_switches(cfg.trainer)
    cl, stem = cfg.trainer.channels_last, cfg.trainer.lookup_stem
    rt = Runtime(device=device, precision=precision, channels_last=cl, reason=why, lookup_stem=stem)
    log.info(
        "training on %s, precision %s (%s), channels_last=%s, lookup_stem=%s, evaluation in fp32",
        device,
        precision,
        why,
        cl,
        stem,
    )
    return rt
