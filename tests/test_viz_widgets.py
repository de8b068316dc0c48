"""The snapshot viewers: the slider redraws its output, the static frames draw ordinary figures."""

from __future__ import annotations

import matplotlib.pyplot as plt

from cso_tutorial.viz import snapshot_slider, static_frames


def test_the_slider_draws_the_frame_it_is_moved_to():
    drawn = []
    slider, output, show = snapshot_slider(5, drawn.append, "frame")
    assert (slider.min, slider.max, slider.value) == (0, 4, 0)
    slider.value = 3
    show(1)
    assert drawn == [3, 1]


def test_static_frames_draw_each_frame_as_a_figure():
    drawn = []

    def draw(k):
        drawn.append(k)
        plt.subplots()

    plt.close("all")
    static_frames(draw, (0, 2.0, 4))
    assert drawn == [0, 2, 4] and all(isinstance(k, int) for k in drawn)
    plt.close("all")
