# Evaluation on the val split (ultralytics validator with the channel-aware letterbox) + COCO cross-check.
conf: 0.001                    # confidence floor of the predictions scored (standard mAP protocol)
iou: 0.7                       # NMS IoU threshold
max_det: 1000                  # detections kept per image (also the COCO maxDets); explicit: VisDrone frames are dense
online_masks: true             # also score dual_mga with val masks from the online ORB cascade (map50_online_masks)
metrics_dir: reports/metrics   # <metrics_dir>/<variant>.json (+ <variant>_pr.json for the PR plot)
crosscheck_tol: 0.01           # max |ultralytics - faster-coco-eval| mAP (fraction) accepted by the cross-check
ignore_overlap: 0.5            # coco_*_ignore: drop GT and detections with more than this area fraction in ignored regions
