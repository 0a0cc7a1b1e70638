"""Results as labelled xarray Datasets: values equal the result's own arrays, units on every variable,
netCDF round trip, and results with different windows combining under an outer join."""

import numpy as np
import pytest

from casadi_tyre import Tyre
from casadi_tyre.model.dynamics import EVENT_TYPES
from casadi_tyre.results import unit_of

xr = pytest.importorskip("xarray")


@pytest.fixture(scope="module")
def reduced():
    return Tyre(modes=200.0)


@pytest.fixture(scope="module")
def statics(reduced):
    return reduced.solve_static(0.02, mu=0.0), reduced.solve_static(0.04, mu=0.0)


@pytest.fixture(scope="module")
def transient(reduced):
    return reduced.run_transient(0.02, ramp_time=0.01, hold_time=0.01, mu=1.0, method="stepper", progress=False)


def units_everywhere(ds):
    missing = [name for name in ds.variables if "units" not in ds[name].attrs]
    assert not missing, f"variables without units: {missing}"


def test_unit_of_suffixes():
    assert [unit_of(k) for k in ("force_y_N", "x_m", "pressure_vertical_Pa", "theta_rad", "t_s", "energy_J",
                                 "element_area_m2", "mu")] == ["N", "m", "Pa", "rad", "s", "J", "m2", "1"]


def test_static_dataset_matches_result(statics):
    res = statics[1]
    ds = res.to_xarray()
    c = res.contact
    assert dict(ds.sizes) == {"element": len(c.node), "node": len(res.theta_rad), "mode": len(res.participation),
                              "column": len(res.eta), "axis": 2}
    np.testing.assert_array_equal(ds["element"].values, c.node)
    np.testing.assert_array_equal(ds["x_m"].values, c.x_m)
    np.testing.assert_array_equal(ds["element_theta_rad"].values, res.theta_rad[c.node])
    for name in ("y_m", "force_x_N", "force_y_N", "gap_m", "slip_m", "pressure_vertical_Pa", "pressure_horizontal_Pa",
                 "in_contact", "state"):
        np.testing.assert_array_equal(ds[name].values, getattr(c, name), err_msg=name)
    np.testing.assert_array_equal(ds["theta_rad"].values, res.theta_rad)
    np.testing.assert_array_equal(ds["u_r_m"].values, res.u_r_m)
    np.testing.assert_array_equal(ds["u_theta_m"].values, res.u_theta_m)
    np.testing.assert_array_equal(ds["eta_m"].values, res.eta)
    np.testing.assert_array_equal(ds["wheel_force_N"].values, res.wheel_force_N)
    assert list(zip(ds["n"].values.tolist(), ds["group"].values.tolist())) == [(n, g) for n, g, _ in res.participation]
    np.testing.assert_array_equal(ds["participation_m"].values, [a for _, _, a in res.participation])
    for name in ("vertical_load_N", "horizontal_force_N", "contact_length_m", "peak_pressure_vertical_Pa",
                 "peak_pressure_horizontal_Pa", "deflection_m", "mu", "breathing_participation_m"):
        assert ds[name].ndim == 0 and float(ds[name]) == getattr(res, name), name
    units_everywhere(ds)
    assert ds["force_y_N"].attrs["units"] == "N" and ds["pressure_vertical_Pa"].attrs["units"] == "Pa"
    assert ds["theta_rad"].attrs["units"] == "rad" and ds["element_area_m2"].attrs["units"] == "m2"
    assert ds["force_y_N"].attrs["long_name"]
    attrs = ds.attrs
    assert attrs["sidewall"] == "linear" and attrs["modes"] == res.modes and attrs["road"] == res.road
    assert attrs["mu"] == res.mu and attrs["deflection_m"] == res.deflection_m and attrs["casadi_tyre_version"]
    assert all(attrs[f"param_{k}"] == v for k, v in res.params.to_dict().items())


def test_different_windows_combine_with_an_outer_join(statics):
    a, b = (r.to_xarray() for r in statics)
    assert a.sizes["element"] < b.sizes["element"]  # the deeper case has the wider window
    both = xr.concat([a, b], dim="case", join="outer", combine_attrs="drop_conflicts")
    assert both.sizes["element"] == len(np.union1d(a["element"], b["element"]))
    assert both.sizes["node"] == a.sizes["node"]
    # every value of each case sits at its own element; elements outside a window are missing
    for k, ds in enumerate((a, b)):
        picked = both["force_y_N"].isel(case=k).sel(element=ds["element"])
        np.testing.assert_array_equal(picked.values, ds["force_y_N"].values)
    outside = np.setdiff1d(b["element"], a["element"])
    assert np.isnan(both["force_y_N"].isel(case=0).sel(element=outside)).all()
    np.testing.assert_array_equal(both["vertical_load_N"].values, [a["vertical_load_N"], b["vertical_load_N"]])


def test_netcdf_round_trip(statics, transient, tmp_path):
    pytest.importorskip("scipy.io")
    for k, ds in enumerate((statics[1].to_xarray(), transient.to_xarray())):
        path = tmp_path / f"result{k}.nc"
        ds.to_netcdf(path, engine="scipy")
        with xr.open_dataset(path, engine="scipy") as back:
            back = back.load()
        assert back.equals(ds)
        assert all(back[name].attrs.get("units") == ds[name].attrs["units"] for name in ds.variables)


def test_transient_dataset_matches_result(transient):
    run = transient
    ds = run.to_xarray()
    assert ds.sizes["time"] == len(run.t_s)
    np.testing.assert_array_equal(ds["time"].values, run.t_s)
    for name in ("vertical_load_N", "horizontal_force_N", "deflection_m", "energy_J"):
        assert ds[name].dims == ("time",)
        np.testing.assert_array_equal(ds[name].values, getattr(run, name), err_msg=name)
    assert ds["participation_m"].dims == ("mode", "time") and ds["eta_m"].dims == ("column", "time")
    np.testing.assert_array_equal(ds["participation_m"].values, run.participation_m)
    np.testing.assert_array_equal(ds["eta_m"].values, run.eta)
    assert list(zip(ds["n"].values.tolist(), ds["group"].values.tolist())) == run.participation_labels
    assert ds["events"].to_series().to_dict() == {k: run.events[k] for k in EVENT_TYPES}
    # the final state, on the static dimensions
    np.testing.assert_array_equal(ds["final_force_y_N"].values, run.final.contact.force_y_N)
    assert float(ds["final_vertical_load_N"]) == run.final.vertical_load_N
    units_everywhere(ds)
    assert ds["energy_J"].attrs["units"] == "J" and ds["time"].attrs["units"] == "s"
    assert ds["final_force_y_N"].attrs["units"] == "N"
    assert ds.attrs["ramp_time_s"] == run.scenario.ramp_time and ds.attrs["method"] == "stepper"
