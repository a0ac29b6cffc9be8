# Export and latency (paper Sec. IV-A edge latency analysis).
variants: [rgb, dual_mga]      # variants exported and timed (must be in ablation.variants); rgb is the MGA-overhead baseline
out_dir: models/export         # <out_dir>/<variant>/{model.onnx,model.pt,export.json} (+ model.engine where TensorRT and a GPU exist)
opset: 17                      # ONNX opset
dynamic: false                 # fixed input shape (what TensorRT on a Jetson wants)
parity_atol: 0.001             # max |onnx - torch| on the raw head outputs (box px and scores) accepted by the parity check
parity_frames: 8               # packed val images the ONNX/PyTorch parity check runs on
tensorrt_half: true            # build the TensorRT engine in FP16 (paper)
latency_frames: 40             # timed val frames per variant and backend (each with the full long-interval history)
latency_warmup: 5              # untimed warm-up frames
latency_dir: reports/latency   # <latency_dir>/<variant>-<backend>.json
