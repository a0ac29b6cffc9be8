# Motion masks (paper Sec. III-C, Algorithm 1; online front end Sec. III-E).
mode: offline                  # (str) offline: SIFT, each interval matched independently (training masks) | online: masks.online
out_dir: data/masks            # (str) <out_dir>/<kind>/<split>/<seq>/<frame>.png (every kind of masks.kinds) and stats/<split>/<seq>.json
intervals:                     # (dict) frame-number offsets: interval k pairs frame t with frame t-k of the same sequence
  short: 1                     # (int) short interval (paper: 1)
  long: 5                      # (int) long interval (paper: 5)
features: sift                 # (str) offline detector: sift (paper) | orb
max_features: 4000             # (int) cap on keypoints per frame (0 = no cap); bounds matching time on 2.7K frames
ratio: 0.75                    # (float) Lowe ratio test threshold for descriptor matches
ransac_reproj_px: 3.0          # (float) RANSAC inlier threshold in pixels (at processing resolution)
min_inliers: 15                # (int) fewer RANSAC inliers than this = failed pair = zero mask for that interval
max_side: 1344                 # (int) longest side processed (0 = native); larger frames are downscaled, masks resized back
tau_s: 12                      # (float) short-interval threshold on the blurred difference (grey levels, low)
tau_l: 25                      # (float) long-interval threshold on the raw difference (grey levels, > tau_s)
blur_ksize: 5                  # (int) Gaussian kernel of the short branch (paper: 5x5)
open_ksize: 3                  # (int) opening kernel of the long branch
close_ksize: 7                 # (int) closing kernel of the fused mask
kernel_shape: ellipse          # (str) morphology kernel shape: ellipse | rect | cross
# Mask kinds (pipeline/motion/kinds.py): one folder of masks and one packed set per kind of masks.kinds (dvc.yaml's pack foreach).
kinds: [short, long, dual, dual_hull]  # (list[str]) the kinds masks computes and pack packs: any non-empty subset of the registry, each once; every run's variant reads one of them (or the oracle)
warmup: longest                # (str) frames without a t-long reference: none (zero long/dual mask, Algorithm 1) | longest (the longest interval with a reference stands in; used by the kinds beyond the paper's only)
kind_params:                   # (dict) the parameters of the kinds beyond Algorithm 1's, by kind
  dual_hull:                   # (dict) the AND closed wider, each part filled to its convex hull, with the warm-up (pipeline/motion/kinds.py; chosen in reports/bench/motion.md)
    close_ksize: 11            # (int) closing kernel before the hulls (the paper's dual: masks.close_ksize)
n_jobs: 2                      # (int) joblib workers (results are bit-identical for any value)
backend: loky                  # (str) joblib backend: loky (local processes) | threading | dask (a Dask cluster)
dask_scheduler: null           # (str | null) dask scheduler address (tcp://host:port); null = a local cluster
online:                        # (dict) online front end (pipeline.stream, latency, online_masks, masks.mode=online)
  features: orb                # (str) detector of the online front end: orb (paper) | sift (for the 135 ms comparison)
  max_features: 500            # (int) ORB keypoints per frame (Hamming matching is quadratic: 1500 cost 4x the detection)
  orb_levels: 1                # (int) ORB pyramid levels: 1 = finest localisation (cascade drift 0.6 px vs 4.9 px with 8)
  window: 5                    # (int) short homographies kept; H(t,t-long) is the product of the last `long` of them
  # long_mode, chosen from `python -m pipeline.bench motion` real_texture (12 sequences x 15 frames, 1360x765 real
  # stills with known homographies and real vehicles, seed 0, 2 shared CPUs; docs/online-frontend.md):
  #   ORB cascade: recall 0.892, false background 2.9e-3, 18.9 ms/frame | direct: 0.883, 7.5e-4, 21.0 ms (1.11x)
  #   ORB refine:  recall 0.915, false background 6.2e-6, 26.9 ms (1.42x; 1.78x in a loaded run) | offline SIFT: 0.915, 1.7e-7
  # refine matches the offline masks' recall and cuts the cascade's false background 470x within the 1.5x cost
  # budget; it still has 37x offline's false background (one textureless plane), so the goal is not fully met.
  # The paper profile keeps cascade (conf/experiment/paper.yaml).
  long_mode: refine            # (str) how H(t,t-long) is obtained: cascade (paper: product of short H's) | direct (match t-long's kept features) | refine (cascade corrected by tracking t-long's keypoints)
  refine_radius_px: 8.0        # (float) long_mode=refine: largest correction of a tracked point to the cascade's prediction
  refine_reproj_px: 0.5        # (float) long_mode=refine: RANSAC threshold of the tracked (sub-pixel) points; 1 px let clusters bend H
