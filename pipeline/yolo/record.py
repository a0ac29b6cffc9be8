"""The model's input record: what a model reads, stored with it so that every loader serves it as it was trained.

One record, one writer (:func:`write_input_record`), one reader (:func:`read_input_record`):

- ``channels``: 3 (colour) or 4 (colour + motion mask);
- ``mask_kind``: the training mask of a 4-channel model (a kind of ``masks.kinds``, or ``oracle``, which the
  online paths refuse), ``None`` for colour only;
- ``pad_fill``: the letterbox fill per channel it was trained with (``[114, 114, 114, 0]`` channel-aware,
  ``[114, 114, 114, 114]`` for the uniform-pad ablation); ``None`` in weights that predate the record, which then
  get the channel-aware fill (:func:`pipeline.contracts.pad_fill`), as before;
- ``imgsz``: (h, w) of the network input.

Where it lives: in a checkpoint, in ``model.yaml`` (pickled with the model); in an ONNX file, in its metadata
(``channels``, ``mask_kind``, ``pad_fill``, ``imgsz`` as text, beside ultralytics' own entries, which agree). A
TensorRT engine is read with its sibling ``.onnx``'s record.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence


KEYS = ("channels", "mask_kind", "pad_fill", "imgsz")


class RecordError(ValueError):
    """A stored input record that cannot be read (the message names the file and the key)."""


@dataclass(frozen=True)
class InputRecord:
    """What a model reads (see the module docstring)."""

    channels: int
    mask_kind: Optional[str] = None
    pad_fill: Optional[tuple[int, ...]] = None
    imgsz: Optional[tuple[int, int]] = None

    def __post_init__(self) -> None:
        # the form only: which kinds exist is the registry's (pipeline.motion.kinds, not imported by pipeline.yolo);
        # the stream checks that its front end computes the recorded kind
        if self.mask_kind is not None and not str(self.mask_kind).isidentifier():
            raise RecordError(f"mask kind {self.mask_kind!r}: expected a mask-kind name (masks.kinds)")
        if self.pad_fill is not None and len(self.pad_fill) != self.channels:
            raise RecordError(f"pad_fill {list(self.pad_fill)} has {len(self.pad_fill)} values for "
                              f"{self.channels} channels")

    def as_dict(self) -> dict[str, Any]:
        """Plain values for ``model.yaml``."""
        return {"channels": self.channels, "mask_kind": self.mask_kind,
                "pad_fill": None if self.pad_fill is None else list(self.pad_fill),
                "imgsz": None if self.imgsz is None else list(self.imgsz)}

    def as_metadata(self) -> dict[str, str]:
        """Text values for ONNX metadata (absent values are left out, ``mask_kind`` ``none`` for colour only)."""
        doc = {"channels": str(self.channels), "mask_kind": self.mask_kind or "none"}
        if self.pad_fill is not None:
            doc["pad_fill"] = str(list(self.pad_fill))
        if self.imgsz is not None:
            doc["imgsz"] = str(list(self.imgsz))
        return doc


def make_record(channels: int, mask: Optional[str] = None, pad_fill: Optional[Sequence[int]] = None,
                imgsz: Any = None) -> InputRecord:
    """An :class:`InputRecord` from plain values: ``mask`` is kept for a 4-channel model only; ``imgsz`` an int
    (square) or (h, w)."""
    channels = int(channels)
    kind = str(mask) if channels == 4 and mask not in (None, "", "none", "None") else None
    fill = None if pad_fill is None else tuple(int(v) for v in pad_fill)
    return InputRecord(channels, kind, fill, None if imgsz is None else _size(imgsz))


def _size(v: Any) -> tuple[int, int]:
    if isinstance(v, str):
        v = ast.literal_eval(v)
    if isinstance(v, (int, float)):
        return int(v), int(v)
    h, w = (list(v) * 2)[:2] if len(v) == 1 else list(v)[:2]
    return int(h), int(w)


def write_input_record(target: Any, record: InputRecord) -> None:
    """Store ``record`` in ``target``: a model (its ``yaml`` dict, pickled into every checkpoint) or the path of an
    ONNX file (its metadata; an entry of ultralytics' that disagrees on ``channels`` is a RecordError)."""
    if not isinstance(target, (str, Path)):
        target.yaml.update(record.as_dict())
        return
    import onnx

    path = Path(target)
    model = onnx.load(str(path))
    props = {p.key: p for p in model.metadata_props}
    if "channels" in props and props["channels"].value != str(record.channels):
        raise RecordError(f"{path}: the exporter recorded channels {props['channels'].value}, the model reads "
                          f"{record.channels}")
    for key, value in record.as_metadata().items():
        if key in props:
            props[key].value = value
        else:
            entry = model.metadata_props.add()
            entry.key, entry.value = key, value
    onnx.save(model, str(path))


def read_input_record(values: Mapping[str, Any], where: str | Path, channels: Optional[int] = None,
                      imgsz: Any = None) -> InputRecord:
    """The record in ``values`` (``model.yaml`` or ONNX metadata) of the file ``where``; ``channels`` / ``imgsz``:
    what the file itself says (graph input, training args) when the record lacks them. A value that cannot be
    read is a :class:`RecordError` naming the file and the key."""
    def get(key: str) -> Any:
        v = values.get(key)
        return None if v in (None, "", "None", "none") else v

    try:
        ch = int(get("channels") if get("channels") is not None else (channels if channels is not None else 3))
        fill = get("pad_fill")
        if isinstance(fill, str):
            fill = ast.literal_eval(fill)
        size = get("imgsz") if get("imgsz") is not None else imgsz
        return make_record(ch, get("mask_kind"), fill, size)
    except (ValueError, TypeError, SyntaxError) as exc:
        raise RecordError(f"{where}: unreadable input record ({exc}); re-export or retrain the model") from None
