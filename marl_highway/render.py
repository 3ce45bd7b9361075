"""Frames of the road: an overview of the whole road above a close-up around the first ego."""

from __future__ import annotations

import numpy as np

from scenarios import Scenario

from .world import OFF_ROAD, World

WIDTH_PX = 800
LANE_PX = 24
VIEW_M = 200.0  # length of road in the close-up
ASPHALT, MARKING, EGO, TRAFFIC, FINISH = (60, 60, 66), (230, 230, 230), (220, 50, 47), (235, 235, 235), (40, 160, 80)


def _strip(world: World, scenario: Scenario, x0_m: float, span_m: float, lane_px: int) -> np.ndarray:
    lanes = scenario.road.lanes
    img = np.empty((lanes * lane_px, WIDTH_PX, 3), dtype=np.uint8)
    img[:] = ASPHALT
    px_per_m = WIDTH_PX / span_m
    for k in range(1, lanes):  # dashed lane markings
        img[k * lane_px - 1, np.arange(WIDTH_PX) % 12 < 6] = MARKING
    finish = int((scenario.road.finish_m - x0_m) * px_per_m)
    if 0 <= finish < WIDTH_PX:
        img[:, finish:finish + 2] = FINISH
    on = np.flatnonzero(world.lane != OFF_ROAD)
    for i in on:
        front = (world.x_m[i] - x0_m) * px_per_m
        back = front - max(world.length_m[i] * px_per_m, 2.0)
        if front < 0 or back >= WIDTH_PX:
            continue
        row = (lanes - 1 - world.lane[i]) * lane_px  # lane 1 at the bottom, as drawn in Fig. 1
        img[row + lane_px // 4: row + 3 * lane_px // 4, max(int(back), 0):int(front) + 1] = (
            EGO if world.is_ego[i] else TRAFFIC)
    return img


def frame(world: World, scenario: Scenario) -> np.ndarray:
    """An RGB ``uint8`` (H, W, 3) frame: overview strip, a separator, then the close-up."""
    overview = _strip(world, scenario, 0.0, scenario.road.length_m, LANE_PX // 2)
    egos = np.flatnonzero(world.is_ego & (world.lane != OFF_ROAD))
    focus = world.x_m[egos[0]] if egos.size else world.x_m[world.is_ego][0]
    close = _strip(world, scenario, focus - VIEW_M / 3, VIEW_M, LANE_PX)
    sep = np.full((4, WIDTH_PX, 3), 255, dtype=np.uint8)
    return np.concatenate([overview, sep, close], axis=0)


def show(img: np.ndarray, viewer=None):
    """Show a frame in a matplotlib window (``human`` mode); returns the viewer to reuse."""
    import matplotlib.pyplot as plt

    if viewer is None:
        fig, ax = plt.subplots(figsize=(WIDTH_PX / 100, img.shape[0] / 100 + 0.2))
        ax.set_axis_off()
        viewer = (fig, ax.imshow(img))
    else:
        viewer[1].set_data(img)
    viewer[0].canvas.draw_idle()
    viewer[0].canvas.flush_events()
    return viewer


def close(viewer) -> None:
    import matplotlib.pyplot as plt

    plt.close(viewer[0])
