"""Shared fixtures: the real composed config, shrunk for tests (lightning-hydra-template style)."""
from __future__ import annotations

from pathlib import Path

import pytest
from omegaconf import DictConfig, OmegaConf

from pipeline.compose import compose_params

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"


def composed(*overrides: str) -> DictConfig:
    """The real conf/ composition with Hydra ``overrides``, as a struct-mode DictConfig."""
    cfg = OmegaConf.create(compose_params(list(overrides)))
    OmegaConf.set_struct(cfg, True)
    return cfg


@pytest.fixture
def smoke_cfg(tmp_path: Path) -> DictConfig:
    """The smoke profile with every output path redirected into ``tmp_path``."""
    cfg = composed("experiment=smoke")
    cfg.synth.out_dir = str(tmp_path / "raw" / "synthetic")
    cfg.data.raw_dir = cfg.synth.out_dir
    cfg.data.interim_dir = str(tmp_path / "interim")
    cfg.data.packed_dir = str(tmp_path / "packed")
    cfg.masks.out_dir = str(tmp_path / "masks")
    cfg.train.out_dir = str(tmp_path / "models")
    cfg.train.timing_dir = str(tmp_path / "reports" / "timing")
    cfg.evaluate.metrics_dir = str(tmp_path / "reports" / "metrics")
    cfg.evaluate.summary_dir = cfg.evaluate.metrics_dir  # composed resolved: it would still name the real reports/metrics
    cfg.export.out_dir = str(tmp_path / "models" / "export")
    cfg.export.latency_dir = str(tmp_path / "reports" / "latency")
    return cfg
