# Evaluation on the val split (ultralytics validator with the channel-aware letterbox) + COCO cross-check.
weights: last                  # (str) last | best: the checkpoint scored, exported, timed and tracked. last = the final epoch's, selected on nothing, so no reported number is chosen on the images it is reported on (demo, smoke); best = the epoch of the highest val fitness, the paper's protocol (selected and reported on val)
conf: 0.001                    # (float) confidence floor of the predictions scored (standard mAP protocol)
iou: 0.7                       # (float) NMS IoU threshold
max_det: 1000                  # (int) detections kept per image (also the COCO maxDets); explicit: VisDrone frames are dense
metrics_dir: reports/metrics   # (str) <metrics_dir>/<variant>.json, info/, pr/, detections/, online/
summary_dir: ${evaluate.metrics_dir}  # (str) summarize's summary.json and map50.json (a profile that reads the demo's run files but summarizes its own run list puts them apart)
reference_metrics_dir: null    # (str|null) report: another profile's metrics_dir holding the same run names (same variants and seeds), shown beside this profile's on the same seeds (the budget names the demo's: 3x beside 1x); null = no such table
crosscheck_tol: 0.01           # (float) max |ultralytics - faster-coco-eval| mAP (fraction) accepted by the cross-check
ignore_overlap: 0.5            # (float) coco_*_ignore: drop GT and detections with more than this area fraction in ignored regions
motion_state_dir: data/motion_state  # (str) motion_state output: <dir>/<split>.json, one state per label row
oracle_masks_dir: data/oracle_masks  # (str) oracle_masks output: <dir>/oracle/<split>/<seq>/<frame>.png, the moving boxes rasterised (its own folder: DVC outputs cannot nest)
motion_threshold_px_per_frame: 0.5   # (float) real data: a box moves when its own speed (camera motion removed) exceeds this
split_recall_conf: 0.25        # (float) confidence of the recall_moving / recall_static operating point (predict default)
online_variants: [dual_mga]    # (list[str]) runs of dual-mask variants also scored on the online front end's val masks
online_modes: [cascade, direct, refine]  # (list[str]) long-interval modes of the online front end measured, each its own online_masks + evaluate_online stage (masks.online.long_mode)
qualitative_frames: 3          # (int) val images whose detections evaluate keeps for Fig. 4 (evenly spread, not picked)
qualitative_conf: 0.25         # (float) confidence floor of those detections (ultralytics' predict default)
qualitative_match_iou: 0.5     # (float) Fig. 4: a detection of both models = class-agnostic IoU >= this
quality_cover: 0.3             # (float) mask_quality: a box counts as covered when at least this share of its pixels is set
quality_speed_bins: [1.0, 2.0, 4.0]  # (list[float]) mask_quality: edges of the speed bins of moving boxes, px/frame at frame resolution (<1, 1-2, 2-4, >=4)
