"""ShipMotion FMU slave: a thin FMI layer over :class:`units.wave.model.ShipMotionModel`.

Parameters are read once, in exit_initialization_mode, into a frozen parameter set; each
step evaluates the model at the end of the step, so outputs depend on time only (the
MRU's double-integration filter, when selected, is the one part with state).
"""

from __future__ import annotations

import math
import traceback
from typing import Any

from pythonfmu.enums import Fmi2Status

from units.common.fmu_base import CranesimSlave
from units.wave.model import (
    OUTPUT_NAMES,
    SeaParameters,
    ShipMotionData,
    ShipMotionModel,
    ShipMotionParameters,
    SineMotion,
)
from units.wave.mru import MruParameters
from units.wave.rao import ParametricRaos, SecondOrderRao, TabulatedRaos, resolve_rao_file

_OUTPUTS = (
    ("heave", "m", "Heave of the ship's reference point, up positive"),
    ("heave_rate", "m/s", "Heave velocity"),
    ("heave_acc", "m/s2", "Heave acceleration"),
    ("roll", "rad", "Roll angle, port side up positive (about ship x)"),
    ("roll_rate", "rad/s", "Roll rate"),
    ("roll_acc", "rad/s2", "Roll acceleration"),
    ("pitch", "rad", "Pitch angle, bow down positive (about ship y)"),
    ("pitch_rate", "rad/s", "Pitch rate"),
    ("pitch_acc", "rad/s2", "Pitch acceleration"),
    ("surge", "m", "Surge of the ship's reference point, world x, forward positive"),
    ("surge_rate", "m/s", "Surge velocity"),
    ("surge_acc", "m/s2", "Surge acceleration"),
    ("sway", "m", "Sway of the ship's reference point, world y, to port positive"),
    ("sway_rate", "m/s", "Sway velocity"),
    ("sway_acc", "m/s2", "Sway acceleration"),
    ("yaw", "rad", "Yaw angle, bow to port positive (about z)"),
    ("yaw_rate", "rad/s", "Yaw rate"),
    ("yaw_acc", "rad/s2", "Yaw acceleration"),
    ("wave_elevation", "m", "Wave elevation at the world point (load.x, load.y), the payload's in the shipped "
                            "systems (kind 1: the prescribed heave)"),
    ("mru.heave", "m", "Heave of the MRU monitoring point as the MRU reports it"),
    ("mru.heave_rate", "m/s", "Heave rate of the MRU monitoring point as the MRU reports it"),
    ("mru.surge", "m", "Surge of the MRU monitoring point as the MRU reports it"),
    ("mru.surge_rate", "m/s", "Surge rate of the MRU monitoring point as the MRU reports it"),
    ("mru.sway", "m", "Sway of the MRU monitoring point as the MRU reports it"),
    ("mru.sway_rate", "m/s", "Sway rate of the MRU monitoring point as the MRU reports it"),
    ("mru.roll", "rad", "Roll as the MRU reports it"),
    ("mru.roll_rate", "rad/s", "Roll rate as the MRU reports it"),
    ("mru.pitch", "rad", "Pitch as the MRU reports it"),
    ("mru.pitch_rate", "rad/s", "Pitch rate as the MRU reports it"),
    ("mru.yaw", "rad", "Yaw as the MRU reports it"),
    ("mru.yaw_rate", "rad/s", "Yaw rate as the MRU reports it"),
)
assert tuple(name for name, _, _ in _OUTPUTS) == OUTPUT_NAMES


class ShipMotion(CranesimSlave):
    description = "Sea state and ship motion in six degrees of freedom, wave elevation at the payload, MRU sensor"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        d = self.declare
        # Sea
        d("sea.kind", "parameter", 1, minimum=0, maximum=3,
          description="0 calm, 1 prescribed sine heave/roll/pitch (the paper), 2 regular wave through RAOs, "
                      "3 JONSWAP sea through RAOs")
        d("sea.Hs", "parameter", 2.5, unit="m", minimum=0.0,
          description="Significant wave height (kind 3); wave height crest to trough (kind 2)")
        d("sea.Tp", "parameter", 7.0, unit="s", minimum=0.0,
          description="Spectral peak period (kind 3); wave period (kind 2)")
        d("sea.gamma", "parameter", 0.0, unit="1",
          description="JONSWAP peak enhancement factor; 0 or negative: DNV-RP-C205 default from Tp/sqrt(Hs)")
        d("sea.seed", "parameter", 1,
          description="Seed of the random wave phases and frequency jitter (kind 3)")
        d("sea.heading", "parameter", 0.75 * math.pi, unit="rad",
          description="Direction the waves travel towards, from ship x towards port: 0 following, "
                      "pi/2 from starboard, pi head seas")
        d("sea.phase", "parameter", 0.0, unit="rad", description="Phase of the regular wave (kind 2)")
        d("sea.n_components", "parameter", 200, description="Number of wave components (kind 3)")
        d("sea.cutoff_low", "parameter", 0.5, unit="1", minimum=0.0,
          description="Lowest wave frequency as a multiple of the peak frequency (kind 3)")
        d("sea.cutoff_high", "parameter", 4.0, unit="1", minimum=0.0,
          description="Highest wave frequency as a multiple of the peak frequency (kind 3)")
        d("sea.jitter", "parameter", 1.0, unit="1", minimum=0.0, maximum=1.0,
          description="Random shift of each component's frequency within its bin, as a fraction of the bin "
                      "width (kind 3); 0 gives equal spacing, which repeats every 2 pi / d omega")
        # Prescribed motion (kind 1)
        for dof, unit, amplitude in (("heave", "m", 1.0), ("roll", "rad", 0.0), ("pitch", "rad", 0.0),
                                     ("surge", "m", 0.0), ("sway", "m", 0.0), ("yaw", "rad", 0.0)):
            d(f"{dof}.amplitude", "parameter", amplitude, unit=unit,
              description=f"Amplitude of the prescribed sine {dof} (kind 1)")
            d(f"{dof}.period", "parameter", 10.0, unit="s", minimum=0.0,
              description=f"Period of the prescribed sine {dof} (kind 1)")
            d(f"{dof}.phase", "parameter", 0.0, unit="rad",
              description=f"Phase of the prescribed sine {dof}: A sin(2 pi t / T + phase) (kind 1)")
        d("ramp_time", "parameter", 5.0, unit="s", minimum=0.0,
          description="Duration of the smooth (C2) start-up ramp of all motion; 0: no ramp")
        # RAOs (kinds 2 and 3)
        d("rao.file", "parameter", "", type_name="String",
          description="CSV of tabulated RAOs (frequency, heading, amplitude and phase per DOF, SI); "
                      "empty: parametric second-order RAOs")
        defaults = ParametricRaos()
        for dof in ("heave", "roll", "pitch"):
            rao = getattr(defaults, dof)
            excitation = "wave elevation" if dof == "heave" else "wave slope"
            d(f"rao.{dof}.natural_period", "parameter", rao.natural_period, unit="s", minimum=0.0,
              description=f"Natural period of the parametric {dof} RAO")
            d(f"rao.{dof}.damping_ratio", "parameter", rao.damping_ratio, unit="1", minimum=0.0,
              description=f"Damping ratio of the parametric {dof} RAO")
            d(f"rao.{dof}.gain", "parameter", rao.gain, unit="1",
              description=f"Long-wave gain of the parametric {dof} RAO on the {excitation}")
        d("rao.hull_length", "parameter", defaults.hull_length, unit="m", minimum=0.0,
          description="Waterline length over which the parametric surge, sway and yaw RAOs average the water's "
                      "horizontal motion")
        d("rao.hull_beam", "parameter", defaults.hull_beam, unit="m", minimum=0.0,
          description="Waterline beam over which the parametric surge, sway and yaw RAOs average the water's "
                      "horizontal motion")
        # MRU
        d("mru.kind", "parameter", 0,
          description="0 ideal (true motion, optional delay and noise), 1 heave by band-limited double "
                      "integration of the measured acceleration, as real MRUs make it")
        for axis in ("x", "y", "z"):
            d(f"mru.{axis}", "parameter", 0.0, unit="m",
              description=f"MRU monitoring point, {axis} in the ship frame")
        d("mru.delay", "parameter", 0.0, unit="s", minimum=0.0, description="MRU output delay")
        d("mru.noise_std", "parameter", 0.0, unit="m", minimum=0.0,
          description="Standard deviation of white noise on the MRU heave (and surge and sway)")
        d("mru.rate_noise_std", "parameter", 0.0, unit="m/s", minimum=0.0,
          description="Standard deviation of white noise on the MRU heave rate (and surge and sway rates)")
        d("mru.angle_noise_std", "parameter", 0.0, unit="rad", minimum=0.0,
          description="Standard deviation of white noise on the MRU roll, pitch and yaw")
        d("mru.angle_rate_noise_std", "parameter", 0.0, unit="rad/s", minimum=0.0,
          description="Standard deviation of white noise on the MRU roll, pitch and yaw rates")
        d("mru.acc_noise_std", "parameter", 0.0, unit="m/s2", minimum=0.0,
          description="Standard deviation of white accelerometer noise (mru.kind 1)")
        d("mru.acc_bias", "parameter", 0.0, unit="m/s2", description="Accelerometer bias (mru.kind 1)")
        d("mru.noise_period", "parameter", 0.01, unit="s", minimum=0.0,
          description="Sample period of the MRU noise (each sample held over one period)")
        d("mru.filter_period", "parameter", 100.0, unit="s", minimum=0.0,
          description="Cut-off period of the heave filter (mru.kind 1); phase and gain errors grow as "
                      "(wave period / filter period)^3")
        d("mru.seed", "parameter", 1, description="Seed of the MRU noise")
        d("load.x", "input", 0.0, unit="m",
          description="World x of the point the wave elevation is evaluated at (the payload's); 0: the reference point")
        d("load.y", "input", 0.0, unit="m",
          description="World y of the point the wave elevation is evaluated at (the payload's); 0: the reference point")
        for name, unit, description in _OUTPUTS:
            d(name, "output", 0.0, unit=unit, description=description,
              **({"depends_on": ["load.x", "load.y"]} if name == "wave_elevation" else {}))

        self._start_time = 0.0
        self._model: ShipMotionModel | None = None
        self._data: ShipMotionData | None = None
        self._error: str | None = None
        self._output_attrs = tuple(name.replace(".", "_") for name in OUTPUT_NAMES)

    # ------------------------------------------------------------------ set-up
    def _parameters(self) -> ShipMotionParameters:
        sea = SeaParameters(
            kind=int(self.sea_kind), hs=float(self.sea_Hs), tp=float(self.sea_Tp),
            gamma=float(self.sea_gamma), seed=int(self.sea_seed), heading=float(self.sea_heading),
            phase=float(self.sea_phase),
            n_components=int(self.sea_n_components), cutoff_low=float(self.sea_cutoff_low),
            cutoff_high=float(self.sea_cutoff_high), jitter=float(self.sea_jitter))
        motions = {dof: SineMotion(float(getattr(self, f"{dof}_amplitude")),
                                   float(getattr(self, f"{dof}_period")),
                                   float(getattr(self, f"{dof}_phase")))
                   for dof in ("heave", "roll", "pitch", "surge", "sway", "yaw")}
        raos: ParametricRaos | TabulatedRaos
        if str(self.rao_file).strip():
            raos = TabulatedRaos.from_csv(resolve_rao_file(str(self.rao_file).strip(), self.resources))
        else:
            raos = ParametricRaos(*(SecondOrderRao(float(getattr(self, f"rao_{dof}_natural_period")),
                                                   float(getattr(self, f"rao_{dof}_damping_ratio")),
                                                   float(getattr(self, f"rao_{dof}_gain")))
                                    for dof in ("heave", "roll", "pitch")),
                                  hull_length=float(self.rao_hull_length), hull_beam=float(self.rao_hull_beam))
        mru = MruParameters(
            kind=int(self.mru_kind), x=float(self.mru_x), y=float(self.mru_y), z=float(self.mru_z),
            delay=float(self.mru_delay), noise_std=float(self.mru_noise_std),
            rate_noise_std=float(self.mru_rate_noise_std), angle_noise_std=float(self.mru_angle_noise_std),
            angle_rate_noise_std=float(self.mru_angle_rate_noise_std), acc_noise_std=float(self.mru_acc_noise_std),
            acc_bias=float(self.mru_acc_bias), noise_period=float(self.mru_noise_period),
            filter_period=float(self.mru_filter_period), seed=int(self.mru_seed))
        return ShipMotionParameters(sea=sea, ramp_time=float(self.ramp_time), raos=raos,
                                    mru=mru, **motions)

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        self._start_time = float(start_time or 0.0)

    def exit_initialization_mode(self) -> None:
        # An exception here would become fmi2Fatal: report it and fail the first step instead.
        try:
            self._model = ShipMotionModel(self._parameters())
            data = ShipMotionData(probe_x=float(self.load_x), probe_y=float(self.load_y))
            self._data = self._model.reset(data, self._start_time)
            self._publish()
            self._error = None
        except Exception as exc:  # noqa: BLE001
            self._model = self._data = None
            self._error = f"ShipMotion set-up failed: {exc}"
            self.log(f"{self._error}\n{traceback.format_exc()}", Fmi2Status.error)

    def _publish(self) -> None:
        assert self._data is not None
        # Plain instance attributes (no descriptors): one dict update is cheaper than 31 setattr.
        self.__dict__.update(zip(self._output_attrs, self._data.outputs.tolist(), strict=True))

    # ------------------------------------------------------------------ stepping
    def step(self, current_time: float, step_size: float) -> bool:
        model, data = self._model, self._data
        if model is None or data is None:
            self.log(self._error or "ShipMotion was not initialised", Fmi2Status.error)
            return False
        t = current_time + step_size
        if current_time < data.time - 1e-9 * max(1.0, abs(current_time)):
            self.log(f"step from t={current_time!r} is before the unit's time {data.time!r}; "
                     "restore a saved FMU state to go back", Fmi2Status.error)
            return False
        data.probe_x, data.probe_y = self.load_x, self.load_y
        # as _publish, from the floats the model has at hand (no round trip through its array)
        self.__dict__.update(zip(self._output_attrs, model.advance_outputs(data, max(t, data.time)), strict=True))
        return True

    # ------------------------------------------------------------------ FMU state
    def internal_state(self) -> dict[str, Any]:
        return {"data": None if self._data is None else self._data.to_dict(), "start_time": self._start_time,
                "error": self._error}

    def restore_internal_state(self, state: dict[str, Any]) -> None:
        self._start_time = float(state.get("start_time", 0.0))
        self._error = state.get("error")
        data = state.get("data")
        if data is None:
            self._model = self._data = None
            return
        if self._model is None:
            # Restoring into an instance that never initialised: parameters came back with the
            # variables, so the (fixed) model can be rebuilt from them.
            self._model = ShipMotionModel(self._parameters())
        self._data = ShipMotionData.from_dict(data)
