import sys, numpy as np, planeloc

data = planeloc.Dataset(sys.argv[1])  # e.g. ../shared/data/tum-fr3-cabinet-keyframes
half = len(data) // 2
builder = planeloc.MapBuilder("planeloc")
for i in range(half):
    builder.add(data.segments(i), data.groundtruth(i), data.camera, data.timestamp(i))
localizer = planeloc.Localizer(builder.freeze(), camera=data.camera)
print(f"{'frame':>5} {'outcome':>10} {'error':>14}  reason")
for window in planeloc.query_windows(range(half, len(data)), 4):
    local, t_world_cam = planeloc.local_map(data, window)
    result = localizer.localize(local)
    error = "-"
    if result.outcome == "recognized":
        d = np.linalg.inv(t_world_cam) @ result.t_map_cam
        angle = np.degrees(np.arccos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1)))
        error = f"{np.linalg.norm(d[:3, 3]):.3f} m {angle:.2f}°"
    print(f"{window[-1]:>5} {result.outcome:>10} {error:>14}  {result.reason or ''}")
