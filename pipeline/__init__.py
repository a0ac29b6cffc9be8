"""Motion-guided YOLOv8n for drone video: the pipeline's modules, one line each.

Stages are run by DVC (``dvc.yaml``, one stage per module, ``python -m pipeline.<name>``); they read params.yaml
and talk to each other only through files (:mod:`pipeline.contracts`). Tools are run by hand. Libraries are
imported by the stages and tools and never run. ``tests/test_architecture.py`` reads this index: every module and
sub-package of ``pipeline/`` stands under exactly one heading, and the stages are exactly dvc.yaml's.

Stages:

- ``synth``: synthetic drone video in the VisDrone2019-VID layout, with ground-truth homographies.
- ``ingest``: VisDrone2019-VID folders or zip files -> frame manifest, YOLO labels, tracks, ignored regions.
- ``masks``: offline dual-interval motion masks (paper Algorithm 1), resumable and swapped in whole.
- ``motion_state``: whether each ground-truth box is moving or static (the AP split by motion state).
- ``oracle_masks``: a control's mask kind: the moving ground-truth boxes rasterised (a ceiling, not deployable).
- ``pack``: frame + motion mask -> one 4-channel PNG per frame, YOLO labels, dataset yaml.
- ``online_masks``: the val set re-packed with the online front end's dual masks (the asymmetric paradigm).
- ``train``: one run (an ablation variant with one seed) trained from scratch with ultralytics.
- ``evaluate``: a trained run scored on val, cross-checked with faster-coco-eval.
- ``summarize``: every variant over its seeds, and its difference to the baseline with an interval.
- ``mask_quality``: every mask kind and online mode against the truth (coverage by speed, false motion, ghosts).
- ``export``: trained weights -> ONNX (+ TensorRT), checked against PyTorch.
- ``latency``: per-frame latency of the front ends and of every exported detector.
- ``track``: multi-object tracking on a variant's detections, scored with TrackEval.
- ``report``: ``reports/tables.md``, the paper's tables beside this run's numbers.
- ``figures``: the paper's figures from what the other stages wrote.

Tools:

- ``stream``: online inference frame by frame, as on the drone: ORB cascade front end + detector (+ tracker).
- ``compose``: conf/ composed into params.yaml with Hydra (what ``dvc exp run -S`` writes).
- ``bench``: (package) the benchmarks, ``python -m pipeline.bench <what>``, written to ``reports/bench/``.

Libraries:

- ``archive``: safe extraction of the official VisDrone zip files.
- ``config``: params.yaml loading and checking, the stages' command line, one-line errors (exit 2).
- ``contracts``: every on-disk format between the stages (the prose is ``docs/contracts.md``).
- ``env``: the machine and runtime versions a measurement ran on.
- ``frontend_config``: the one factory from ``masks.*`` to an offline or online motion front end.
- ``io``: atomic file writing, and one-line errors for outputs that cannot be written.
- ``mot``: multi-object tracking scores through TrackEval with the VisDrone-MOT rules.
- ``paper``: the paper's own numbers (Section IV), as data.
- ``parity``: whether two runtimes of one detector agree (the export stage's check, the GPU check's).
- ``results``: reading what the evaluation stages wrote, for report, figures and summarize.
- ``runtime``: the online per-frame loop and frame sources shared by stream and track.
- ``scene``: the synthetic video generator (pure functions, no files).
- ``schema``: the typed schema of params.yaml, every key of conf/ with its type.
- ``scoring``: COCO mAP, ignored regions, AP split by motion state, class-agnostic AP, mask coverage, on plain arrays.
- ``stats``: paired statistics over seeds: mean and SD, the t interval of a paired difference, seeds needed.
- ``timing``: one definition of median / p95 / mean of per-frame timings.
- ``visdrone``: the VisDrone-VID / VisDrone-MOT annotation format and its drop rules.
- ``motion``: (package) motion cues as pure array functions: SIFT/ORB, RANSAC, the dual-interval masks.
- ``yolo``: (package) everything that touches ultralytics or torch: MGA, models, data, training, inference, export.
"""
