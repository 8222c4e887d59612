"""Running a training job: the loop (`loop.train`) in compiled chunks, and what surrounds it.

progress (the bar), metrics (metrics.jsonl and .csv), run_folder (a folder's rules, its saved params),
checkpoint (orbax checkpoints and params files, with digests), validation (the end-of-run check), memory
(sizing a run before it allocates), fine_tune (starting from another run), loggers (TensorBoard, W&B),
distributed (meshes and sharded programs over devices and hosts), sweep (a grid of settings in one program).
"""
