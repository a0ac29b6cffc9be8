"""The typed schema of params.yaml (OmegaConf structured configs): every key of conf/ with its type.

:func:`pipeline.config.load_params` checks the params file against it, so a wrong type is one clear error line naming
the key (``train.epochs: Value 'abc' could not be converted to Integer``) before any work starts, and keys with a
fixed set of values are checked against it (:data:`CHOICES`). The comments in conf/ start with the same types; a
test checks that conf/ and this file agree key for key.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from omegaconf import MISSING


@dataclass
class DataConf:
    source: str = MISSING
    raw_dir: str = MISSING
    interim_dir: str = MISSING
    packed_dir: str = MISSING
    splits: List[str] = MISSING
    sample_every: Dict[str, int] = MISSING
    skip_bad: bool = MISSING
    n_jobs: int = MISSING


@dataclass
class SynthConf:
    seed: int = MISSING
    out_dir: str = MISSING
    width: int = MISSING
    height: int = MISSING
    frames: int = MISSING
    train_sequences: int = MISSING
    val_sequences: int = MISSING
    sample_every: Dict[str, int] = MISSING
    targets: List[int] = MISSING
    clutter: List[int] = MISSING
    classes: List[int] = MISSING
    target_size: List[float] = MISSING
    speed: List[float] = MISSING
    jpeg_quality: int = MISSING
    noise_sigma: float = MISSING
    flicker: float = MISSING
    jitter_px: float = MISSING
    static_targets: List[int] = MISSING
    motion_blur: float = MISSING
    low_contrast: float = MISSING


@dataclass
class IntervalsConf:
    short: int = MISSING
    long: int = MISSING


@dataclass
class OnlineConf:
    features: str = MISSING
    max_features: int = MISSING
    orb_levels: int = MISSING
    window: int = MISSING
    long_mode: str = MISSING
    refine_radius_px: float = MISSING
    refine_reproj_px: float = MISSING


@dataclass
class MasksConf:
    mode: str = MISSING
    out_dir: str = MISSING
    intervals: IntervalsConf = field(default_factory=IntervalsConf)
    features: str = MISSING
    max_features: int = MISSING
    ratio: float = MISSING
    ransac_reproj_px: float = MISSING
    min_inliers: int = MISSING
    max_side: int = MISSING
    tau_s: float = MISSING
    tau_l: float = MISSING
    blur_ksize: int = MISSING
    open_ksize: int = MISSING
    close_ksize: int = MISSING
    kernel_shape: str = MISSING
    kinds: List[str] = MISSING
    warmup: str = MISSING
    kind_params: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    n_jobs: int = MISSING
    backend: str = MISSING
    dask_scheduler: Optional[str] = MISSING
    online: OnlineConf = field(default_factory=OnlineConf)


@dataclass
class ModelConf:
    mga_hidden: int = MISSING


@dataclass
class TrainConf:
    epochs: int = MISSING
    batch: int = MISSING
    nbs: int = MISSING
    cpu_threads: int = MISSING
    imgsz: int = MISSING
    optimizer: str = MISSING
    warmup_epochs: float = MISSING
    lr0: float = MISSING
    device: str = MISSING
    workers: int = MISSING
    close_mosaic: int = MISSING
    mosaic: float = MISSING
    hsv_h: float = MISSING
    hsv_s: float = MISSING
    hsv_v: float = MISSING
    fliplr: float = MISSING
    patience: int = MISSING
    plots: bool = MISSING
    val_every: int = MISSING
    prefetch: bool = MISSING
    out_dir: str = MISSING
    timing_dir: str = MISSING


@dataclass
class VariantConf:
    arch: str = MISSING
    mask: str = MISSING
    channels: int = MISSING
    fusion: str = MISSING
    pad: str = MISSING
    init: str = "default"  # optional in conf (see OPTIONAL)
    train: Dict[str, Any] = field(default_factory=dict)  # optional: ultralytics train args for this variant only
    export: Dict[str, Any] = field(default_factory=dict)  # optional: export.* keys for this variant (parity_atol)


@dataclass
class RunConf:
    variant: str = MISSING
    seed: int = MISSING
    mask: Optional[str] = None  # the variant's mask, written out so that dvc.yaml can name the run's packed set


@dataclass
class AblationConf:
    variants: Dict[str, VariantConf] = MISSING
    runs: Dict[str, RunConf] = MISSING


@dataclass
class EvaluateConf:
    weights: str = MISSING
    conf: float = MISSING
    iou: float = MISSING
    max_det: int = MISSING
    metrics_dir: str = MISSING
    summary_dir: str = MISSING
    reference_metrics_dir: Optional[str] = None
    crosscheck_tol: float = MISSING
    ignore_overlap: float = MISSING
    motion_state_dir: str = MISSING
    oracle_masks_dir: str = MISSING
    motion_threshold_px_per_frame: float = MISSING
    split_recall_conf: float = MISSING
    online_variants: List[str] = MISSING
    online_modes: List[str] = MISSING
    qualitative_frames: int = MISSING
    qualitative_conf: float = MISSING
    qualitative_match_iou: float = MISSING
    quality_cover: float = MISSING
    quality_speed_bins: List[float] = MISSING


@dataclass
class ExportConf:
    variants: List[str] = MISSING
    out_dir: str = MISSING
    opset: int = MISSING
    dynamic: bool = MISSING
    parity_atol: float = MISSING
    parity_frames: int = MISSING
    parity_match_iou: float = MISSING
    predict_conf: float = MISSING
    predict_max_det: int = MISSING
    tensorrt_half: bool = MISSING
    latency_frames: int = MISSING
    latency_warmup: int = MISSING
    mga_overhead_goal: float = MISSING
    latency_dir: str = MISSING


@dataclass
class TrackConf:
    variants: List[str] = MISSING
    trackers: List[str] = MISSING
    conf: float = MISSING
    iou: float = MISSING
    max_det: int = MISSING
    device: str = MISSING
    max_frames: int = MISSING
    classes: List[int] = MISSING


@dataclass
class Params:
    """params.yaml as a whole."""

    data: DataConf = field(default_factory=DataConf)
    synth: SynthConf = field(default_factory=SynthConf)
    masks: MasksConf = field(default_factory=MasksConf)
    model: ModelConf = field(default_factory=ModelConf)
    train: TrainConf = field(default_factory=TrainConf)
    ablation: AblationConf = field(default_factory=AblationConf)
    evaluate: EvaluateConf = field(default_factory=EvaluateConf)
    export: ExportConf = field(default_factory=ExportConf)
    track: TrackConf = field(default_factory=TrackConf)
    profile: str = MISSING
    seed: int = MISSING


CHOICES: dict[str, tuple[Any, ...]] = {
    "data.source": ("synthetic", "visdrone"),
    "masks.mode": ("offline", "online"),
    "masks.features": ("sift", "orb"),
    "masks.kernel_shape": ("ellipse", "rect", "cross"),
    "masks.warmup": ("none", "longest"),
    "masks.backend": ("loky", "threading", "multiprocessing", "dask"),
    "masks.online.features": ("sift", "orb"),
    "masks.online.long_mode": ("cascade", "direct", "refine"),
    "ablation.variants.*.arch": ("yolov8n", "yolov8s", "yolo11n", "rtdetr-l"),
    "ablation.variants.*.channels": (3, 4),
    "ablation.variants.*.fusion": ("none", "mga", "concat"),
    "ablation.variants.*.pad": ("channel_aware", "uniform"),
    "ablation.variants.*.init": ("default", "identity"),
    "evaluate.weights": ("last", "best"),
    "evaluate.online_modes.*": ("cascade", "direct", "refine"),
    "track.trackers.*": ("bytetrack", "botsort_own_gmc", "botsort"),
    "track.classes.*": tuple(range(10)),
}
"""Keys with a fixed set of values (``*`` = every item of a dict or list). Each tuple is the code's own constant
written out (this module stays import-light); tests/test_schema.py checks that they agree."""

CHOICES_FROM: dict[str, str] = {
    "ablation.runs.*.mask": "masks.kinds",
}
"""Keys whose values must be among another key's list: the mask a run reads is one of ``masks.kinds`` (any subset of
the registry of :mod:`pipeline.motion.kinds`; the masks stage refuses a kind that is not registered). Variants that no
run uses may name other kinds."""

CHOICES_ALSO: dict[str, tuple[Any, ...]] = {
    "ablation.runs.*.mask": ("oracle",),
}
"""Values allowed beside a :data:`CHOICES_FROM` list: the oracle control's mask (stage oracle_masks: drawn from the
ground truth, so not a kind of the registry)."""

OPTIONAL: tuple[str, ...] = ("ablation.variants.*.init", "ablation.variants.*.train", "ablation.variants.*.export")
"""Keys that conf/ may leave out (the schema's default applies)."""

GROUPS: tuple[str, ...] = ("data", "synth", "masks", "model", "train", "ablation", "evaluate", "export",
                           "track", "experiment")
"""The Hydra config groups of conf/ (``group=option`` switches them when composing, never in a stage)."""
