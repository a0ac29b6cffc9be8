# Evaluation on the val split (ultralytics validator with the channel-aware letterbox).
conf: 0.001                    # confidence floor of the predictions scored (standard mAP protocol)
iou: 0.7                       # NMS IoU threshold
max_det: 1000                  # detections kept per image; explicit because VisDrone frames are dense
online_masks: true             # also score dual_mga with val masks from the online ORB cascade
metrics_dir: reports/metrics   # <metrics_dir>/<variant>.json (+ <variant>_pr.json for the PR plot)
