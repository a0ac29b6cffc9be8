# Export and latency (paper Sec. IV-A edge latency analysis).
variants: [rgb, dual_mga]      # (list[str]) variants exported and timed (in ablation.variants); rgb is the MGA-overhead baseline
out_dir: models/export         # (str) <out_dir>/<variant>/{model.onnx,model.pt,export.json} (+ model.engine with TensorRT and a GPU)
opset: 17                      # (int) ONNX opset
dynamic: false                 # (bool) fixed input shape (what TensorRT on a Jetson wants)
parity_atol: 0.001             # (float) max |onnx - torch| on the raw head outputs (box px and scores) accepted by the parity check
parity_frames: 8               # (int) packed val images the ONNX/PyTorch parity check runs on
parity_match_iou: 0.99         # (float) two runtimes' detections are the same when of one class and IoU >= this
predict_conf: 0.25             # (float) the deployment operating point (ultralytics' predict default): parity and latency NMS
predict_max_det: 300           # (int) detections per frame at that operating point
tensorrt_half: true            # (bool) build the TensorRT engine in FP16 (paper)
latency_frames: 40             # (int) timed val frames per variant and backend (each with the full long-interval history)
latency_warmup: 5              # (int) untimed warm-up frames
mga_overhead_goal: 1.05        # (float) goal for the MGA detector's time over rgb's on the same backend (paper: 1.104 on a Jetson)
latency_dir: reports/latency   # (str) <latency_dir>/<variant>-<backend>.json
