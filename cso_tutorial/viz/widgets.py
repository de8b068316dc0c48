"""ipywidgets viewers: a slider that steps through the snapshots of a run, and the same frames as
ordinary figures for views that show no widgets (a rendered page, GitHub, a headless run)."""

from __future__ import annotations

import matplotlib.pyplot as plt


def snapshot_slider(n: int, draw, description: str = "snapshot"):
    """An ipywidgets slider over ``n`` snapshots that redraws with ``draw(k)``.

    Returns ``(slider, output, show)``: display ``slider`` and ``output`` in a notebook and move
    the slider, or call ``show(k)`` (or set ``slider.value``) to drive it from code, which is
    what a headless run does.
    """
    import ipywidgets as widgets

    slider = widgets.IntSlider(
        value=0, min=0, max=max(n - 1, 0), step=1, description=description, continuous_update=False
    )
    output = widgets.Output()

    def show(k: int) -> None:
        output.clear_output(wait=True)
        with output:
            draw(int(k))
            plt.show()

    slider.observe(lambda change: show(change["new"]), names="value")
    return slider, output, show


def static_frames(draw, ks) -> None:
    """Draw the frames ``ks`` with ``draw(k)`` as ordinary figures, one after the other.

    A widget's output lives in the widget state, which a static view of the notebook does not
    show; these figures stay in the cell's output. Use it next to :func:`snapshot_slider` with a
    few telling frames (the first, one in the middle, the last).
    """
    for k in ks:
        draw(int(k))
        plt.show()
