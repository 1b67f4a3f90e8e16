"""Rig configuration: drive and load machines, sensors. Defaults are those of a typical reducer test bench, scaled
to the reducer's rating where a real bench would be (torque flange ranges)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from rv_msgs_py.units import celsius_to_kelvin
from rv_sim_node.params.errors import ParameterError, Problem
from rv_sim_node.params.reducer import Reducer
from rv_sim_node.params.schema import build, spec
from rv_sim_node.params.yamlfile import read_yaml_file, require_mapping

SEED_MAX = 2 ** 31 - 1  # the top of a noise seed: the sim node's `seed` parameter's (a ROS integer range's) top


@dataclass(frozen=True, kw_only=True)
class DriveConfig:
    """Servo drive on the input: speed PI loop (and a position P loop around it), torque limit."""

    speed_bandwidth_hz: float = spec(40.0, lo=0.1, hi=2000.0)
    position_bandwidth_hz: float = spec(8.0, lo=0.01, hi=500.0)
    torque_limit_nm: float | None = spec(None, lo=0.0, lo_open=True, doc="default: 3x the rated input torque")


@dataclass(frozen=True, kw_only=True)
class LoadConfig:
    """Load machine on the output: torque-controlled (with its torque limit), a brake, or free."""

    torque_limit_nm: float | None = spec(None, lo=0.0, lo_open=True, doc="default: 3x the rated output torque")
    brake_smoothing_rad_s: float = spec(0.01, lo=1e-6, doc="speed over which a brake's torque reverses (tanh)")


@dataclass(frozen=True, kw_only=True)
class EncoderConfig:
    """Rotary encoder: resolution in bits per revolution, optional graduation/eccentricity error harmonics."""

    bits: int = spec(20, lo=8, hi=32)
    rate_hz: float = spec(10000.0, lo=1.0, hi=1e6)
    error_harmonics: list[list[float]] = spec(
        [], doc="[order, amplitude_rad, phase_rad] per harmonic of the shaft angle")

    def check(self, path: str, problems: list[Problem]) -> None:
        for i, h in enumerate(self.error_harmonics):
            if len(h) != 3:
                problems.append(Problem(f"{path}.error_harmonics[{i}]", h, "must be [order, amplitude_rad, phase_rad]"))


@dataclass(frozen=True, kw_only=True)
class TorqueSensorConfig:
    """Torque flange: range (clips), white noise, 2nd-order low-pass bandwidth, offset."""

    range_nm: float = spec(lo=0.0, lo_open=True)
    noise_rms_nm: float = spec(lo=0.0)
    bandwidth_hz: float = spec(1000.0, lo=1.0)
    offset_nm: float = spec(0.0)
    rate_hz: float = spec(10000.0, lo=1.0, hi=1e6)


@dataclass(frozen=True, kw_only=True)
class AccelerometerConfig:
    """Three-axis housing IEPE accelerometer (x radial, y tangential, z axial at its mounting point) on a DAQ
    channel: the sensor gives volts at its true sensitivity, the DAQ clips and quantizes them, and the rig converts
    back to acceleration with the nominal (calibration-sheet) sensitivity."""

    rate_hz: float = spec(25600.0, lo=1.0, hi=1e6)
    range_g: float = spec(50.0, lo=0.0, lo_open=True, doc="the sensor's own measuring range (it saturates beyond)")
    sensitivity_mv_per_g: float = spec(100.0, lo=0.01, hi=1e5, doc="nominal sensitivity, as on the calibration sheet")
    sensitivity_error_percent: float = spec(0.0, lo=-50.0, hi=50.0,
                                            doc="true minus nominal sensitivity (calibration tolerance, e.g. +-5 %)")
    daq_range_v: float = spec(10.0, lo=0.01, hi=100.0, doc="DAQ input range +-V (clips)")
    daq_bits: int = spec(24, lo=8, hi=32, doc="DAQ resolution over the full +-range")
    noise_density_g_per_sqrt_hz: float = spec(2e-5, lo=0.0)
    bandwidth_hz: float = spec(10000.0, lo=1.0)
    mounted_resonance_hz: float = spec(30000.0, lo=10.0)
    resonance_q: float = spec(15.0, lo=0.5, hi=1000.0)


@dataclass(frozen=True, kw_only=True)
class ThermometerConfig:
    """The case thermometer: a Pt100 on the housing through its transmitter, read at a low rate (the case's time
    constant is minutes): white noise, then the reading's resolution. The temperature differences are in kelvin
    (= degrees Celsius)."""

    rate_hz: float = spec(10.0, lo=0.1, hi=1000.0)
    noise_rms_kelvin: float = spec(0.01, lo=0.0, hi=10.0)
    resolution_kelvin: float = spec(0.01, lo=0.0, hi=1.0, doc="step of the readings; 0: not quantized")


# a sampled channel's low-pass (the accelerometer's anti-alias filter, a torque flange's bandwidth) must cut off
# below the Nyquist frequency, or the samples alias: a 24-bit delta-sigma DAQ's own filter passes up to about 0.45
# of its sample rate, which is also where the channels' discrete filters stop being representable
ANTI_ALIAS_MAX_FRACTION = 0.45


@dataclass(frozen=True, kw_only=True)
class SensorsConfig:
    """The rig's sensors. The two encoders sample on one clock (one block stream, `encoders`), and so do the two
    torque flanges (`torque`): each pair must share its rate_hz. A flange left out takes the other's rate and
    bandwidth."""

    input_encoder: EncoderConfig = spec(EncoderConfig(bits=20))
    output_encoder: EncoderConfig = spec(EncoderConfig(bits=23))
    input_torque: TorqueSensorConfig | None = None
    output_torque: TorqueSensorConfig | None = None
    accelerometer: AccelerometerConfig = spec(AccelerometerConfig())
    case_thermometer: ThermometerConfig = spec(ThermometerConfig())

    def check(self, path: str, problems: list[Problem]) -> None:
        problems.extend(sensor_rate_problems(self, path))


def sensor_rate_problems(sensors: SensorsConfig, path: str = "sensors") -> list[Problem]:
    """The rules that tie the sensors' rates together (see SensorsConfig); also for a config whose rates were
    replaced after loading (the sim node's rate parameters)."""
    problems = []
    pre = f"{path}." if path else ""
    pairs = (("input_encoder", "output_encoder", "the encoders"),
             ("input_torque", "output_torque", "the torque flanges"))
    for a, b, what in pairs:
        ca, cb = getattr(sensors, a), getattr(sensors, b)
        if ca is not None and cb is not None and ca.rate_hz != cb.rate_hz:
            problems.append(Problem(f"{pre}{b}.rate_hz", cb.rate_hz,
                                    f"must equal {a}.rate_hz ({ca.rate_hz:g}): {what} sample on one clock, in one "
                                    "block stream"))
    for name in ("input_torque", "output_torque", "accelerometer"):
        c = getattr(sensors, name)
        if c is not None and c.bandwidth_hz >= ANTI_ALIAS_MAX_FRACTION * c.rate_hz:
            problems.append(Problem(f"{pre}{name}.bandwidth_hz", c.bandwidth_hz,
                                    f"its low-pass, the channel's anti-alias filter, must cut off below "
                                    f"{ANTI_ALIAS_MAX_FRACTION:g} x rate_hz = {ANTI_ALIAS_MAX_FRACTION * c.rate_hz:g} "
                                    "Hz (else the samples alias)"))
    return problems


@dataclass(frozen=True, kw_only=True)
class RigConfig:
    drive: DriveConfig = spec(DriveConfig())
    load: LoadConfig = spec(LoadConfig())
    sensors: SensorsConfig = spec(SensorsConfig())
    ambient_temperature_k: float = spec(celsius_to_kelvin(20.0), lo=celsius_to_kelvin(-40.0),
                                        hi=celsius_to_kelvin(60.0),
                                        doc="the room's temperature (-40 to 60 C): the case's at the start where the "
                                            "reducer gives none (friction.case_temperature_k), and the heat "
                                            "balance's sink (housing.thermal_capacity_j_per_k)")
    seed: int = spec(0, lo=0, hi=SEED_MAX, doc="the sensors' noise seed")


def default_rig_config(reducer: Reducer, base: RigConfig | None = None, seed: int | None = None) -> RigConfig:
    """Fill what scales with the reducer's rating: torque flanges (output range 3x rated, input range 4x rated input
    torque, noise 0.02 % of range) and the machines' torque limits (3x rated). seed: the sensors' noise seed
    instead of base's (0 to SEED_MAX; ParameterError otherwise)."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX):
        raise ParameterError("rig config", [Problem("seed", seed, f"must be an integer in 0..{SEED_MAX}")])
    cfg = base or RigConfig()
    from rv_sim_node.kinematics import reduction_ratio

    rated = reducer.rated.torque_nm
    t_in = rated / reduction_ratio(reducer)
    sensors = cfg.sensors
    given = sensors.input_torque or sensors.output_torque
    # a flange left out samples with the other, through the same filter
    rate = {"rate_hz": given.rate_hz, "bandwidth_hz": given.bandwidth_hz} if given is not None else {}
    if sensors.input_torque is None:
        sensors = dataclasses.replace(sensors, input_torque=TorqueSensorConfig(
            range_nm=4.0 * t_in, noise_rms_nm=2e-4 * 4.0 * t_in, **rate))
    if sensors.output_torque is None:
        sensors = dataclasses.replace(sensors, output_torque=TorqueSensorConfig(
            range_nm=3.0 * rated, noise_rms_nm=2e-4 * 3.0 * rated, **rate))
    drive = cfg.drive
    if drive.torque_limit_nm is None:
        drive = dataclasses.replace(drive, torque_limit_nm=3.0 * t_in)
    load = cfg.load
    if load.torque_limit_nm is None:
        load = dataclasses.replace(load, torque_limit_nm=3.0 * rated)
    cfg = dataclasses.replace(cfg, sensors=sensors, drive=drive, load=load)
    if seed is not None:
        cfg = dataclasses.replace(cfg, seed=seed)
    return cfg


def load_rig_config(path: str | Path, reducer: Reducer) -> RigConfig:
    """Rig configuration from a YAML file (every field optional), completed by default_rig_config."""
    data = read_yaml_file(path, "rig config")
    data = {} if data is None else require_mapping(data, str(path))  # an empty file: every field its default
    problems: list[Problem] = []
    cfg = build(RigConfig, data, "", problems)
    if problems:
        raise ParameterError(str(path), problems)
    return default_rig_config(reducer, cfg)
