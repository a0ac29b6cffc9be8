# Evaluation on the val split (ultralytics validator with the channel-aware letterbox) + COCO cross-check.
conf: 0.001                    # confidence floor of the predictions scored (standard mAP protocol)
iou: 0.7                       # NMS IoU threshold
max_det: 1000                  # detections kept per image (also the COCO maxDets); explicit: VisDrone frames are dense
online_variants: [dual_mga]    # variants also scored on the online front end's val masks (online_masks stage)
online_modes: [cascade]        # long-interval modes of the online front end measured (masks.online.long_mode)
qualitative_frames: 3          # val images whose detections evaluate keeps for Fig. 4 (evenly spread, not picked)
qualitative_conf: 0.25         # confidence floor of those detections (ultralytics' predict default)
metrics_dir: reports/metrics   # <metrics_dir>/<variant>.json (+ <variant>_pr.json for the PR plot)
crosscheck_tol: 0.01           # max |ultralytics - faster-coco-eval| mAP (fraction) accepted by the cross-check
ignore_overlap: 0.5            # coco_*_ignore: drop GT and detections with more than this area fraction in ignored regions
