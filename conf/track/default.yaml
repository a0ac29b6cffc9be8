# Tracking downstream of the detector (beyond the paper: its future work). Stage track@<variant>-<tracker>:
# ultralytics' trackers over the val sequences, scored with TrackEval under the VisDrone-MOT toolkit's rules.
variants: [rgb, dual_mga]      # (list[str]) detectors tracked: the seed-0 runs <train.out_dir>/<variant>/weights/<evaluate.weights>.pt
trackers: [bytetrack, botsort_own_gmc, botsort]  # (list[str]) bytetrack | botsort_own_gmc (BoT-SORT's own sparse optical flow) | botsort (our H(t, t-1) as its GMC)
conf: 0.1                      # (float) detector confidence floor fed to the trackers (ultralytics' `yolo track` default)
iou: 0.7                       # (float) NMS IoU of the detector
max_det: 300                   # (int) detections per frame
device: ${train.device}        # (str) detector device: cpu | 0 | cuda:0 (ultralytics spellings; default: the training device, its first GPU)
max_frames: 0                  # (int) frames tracked per val sequence, from its first (0 = all)
classes: [0, 3, 4, 5, 8]       # (list[int]) evaluated 0-based classes: the VisDrone-MOT toolkit's pedestrian, car, van, truck, bus
