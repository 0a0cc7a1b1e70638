"""Figures: legends covering twin axes, a visible "no contact" note, the breathing mode named."""

import numpy as np
import pytest

from casadi_tyre import ModalBasis, Tyre, plotting


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions save (kept open for inspection)."""
    saved = []
    original = plotting.save_figure

    def keep(fig, path):
        saved.append(fig)
        fig.canvas.draw()  # lay out as when written
        fig.savefig(path)
        return path

    monkeypatch.setattr(plotting, "save_figure", keep)
    yield saved
    for fig in saved:
        plotting.plt.close(fig)
    assert original is not keep


def texts(ax):
    return [t.get_text() for t in ax.texts]


@pytest.fixture(scope="module")
def reduced():
    return Tyre(modes=200.0)


def test_transient_top_panel_legend_covers_both_axes(figures, tmp_path, reduced):
    run = reduced.run_transient(0.01, ramp_time=0.02, hold_time=0.01, mu=1.0, compile=False)
    plotting.plot_transient(run, tmp_path / "t.png")
    top = figures[0].axes[0]
    legend = top.get_legend()
    assert legend is not None
    assert [t.get_text() for t in legend.get_texts()] == ["vertical load", "road deflection"]
    twin = [ax for ax in figures[0].axes if ax is not top and ax.bbox.bounds == top.bbox.bounds]
    assert len(twin) == 1
    for handle, line in zip(legend.legend_handles, [top.get_lines()[0], twin[0].get_lines()[0]]):
        assert (handle.get_color(), handle.get_linestyle()) == (line.get_color(), line.get_linestyle())
    assert twin[0].get_lines()[0].get_linestyle() == "--"  # the deflection line on the second axis
    assert (tmp_path / "t.png").stat().st_size > 10_000


def test_static_plot_without_contact_says_so(figures, tmp_path, reduced):
    result = reduced.solve_static(0.0, mu=0.0)
    assert not np.any(result.contact.in_contact)  # d = 0: the inflated tyre only touches the road
    plotting.plot_static(result, tmp_path / "none.png")
    pressure_panels = figures[0].axes[:2]
    for ax in pressure_panels:
        assert any(t.startswith("no contact at d = 0.00 mm") for t in texts(ax))
    contact = reduced.solve_static(0.02, mu=0.0)
    plotting.plot_static(contact, tmp_path / "some.png")
    assert all(not texts(ax) for ax in figures[1].axes[:2])


def test_modes_plot_names_breathing(figures, tmp_path, params):
    plotting.plot_modes(ModalBasis(params, "linear", "complete"), tmp_path / "m.png")
    titles = [ax.get_title() for ax in figures[0].axes if ax.get_visible()]
    assert titles[0].startswith("breathing: 610.5 Hz") and titles[1].startswith("radial n = 1: 88.0 Hz")
