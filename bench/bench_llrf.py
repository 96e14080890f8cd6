"""Benchmark: one second of CW operation of the LLRF simulation at T = 1 µs (1e6 samples).

TRIUMF-like CW case (1.3 GHz, R/Q 1036 Ohm, Q_L 1e6, 10 MV/m, 10 mA on crest), RF loop closed with
the default PI gains and one sample of delay, a 20-mode mechanical plant (40 states, 50 Hz to
5 kHz, ζ = 0.01, K_L = −1 Hz/(MV/m)²) driven by a white microphonic force of 20 N rms (tens of Hz
rms detuning). Prints the compile (or cache load) time of the numba kernel, the wall time of the
run and the samples per second (target <= 3 s on the 2-core machine), and the rms phase and
amplitude errors for reference.

    python bench/bench_llrf.py [n_samples] [--plant rom/detuning_plant_mid-fixed.json]

``--plant``: the detuning plant of a `cavityrom run` (every driven longitudinal mode up to
``control.spillover_fmax_hz``, with its Lorentz and helium inputs) instead of the synthetic one;
then the TESLA figures of that run's rf stage are not needed: the cavity stays the TRIUMF one.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from cavityrom.llrf import (
    CavityParameters,
    RFLoop,
    beam_current,
    default_gains,
    drive_for,
    plant_from_modes,
    simulate,
    steady_state,
)


def main(argv: list[str]) -> None:
    plant_file = None
    if "--plant" in argv:
        i = argv.index("--plant")
        plant_file, argv = argv[i + 1], argv[:i] + argv[i + 2:]
    n = int(argv[0]) if argv else 1_000_000
    t_s = 1e-6
    cav = CavityParameters(1.3e9, 1036.0, 1e6, 1.038)
    rng = np.random.default_rng(0)
    k = 20
    f = np.linspace(50.0, 5000.0, k)
    w = 2 * np.pi * f
    b = np.zeros((k, 3))
    b[:, 0] = w**2                                        # 1 Hz/N static per mode
    b[:, 1] = -w**2 / k                                   # K_L = −1 Hz/(MV/m)² in total
    b[:, 2] = rng.normal(size=k)
    plant = plant_from_modes(f, 0.01, 1.0, b, rng.normal(size=k) * 1e-6, np.ones(k))
    mic_rms = 20.0
    if plant_file:
        from cavityrom.llrf.study import plant_of
        from cavityrom.rom.model import ModalROM

        plant = plant_of(ModalROM.load(plant_file))
        mic_rms = 1.0
    v = cav.voltage_for_eacc(10.0)
    i0 = 0.01
    gains = default_gains(cav, t_s, 1)
    loop = RFLoop(gains.kp, gains.ki_per_s, t_s)
    x0 = steady_state(plant, [0.0, 100.0, 0.0])
    df0 = plant.static_lorentz_hz_per_mv2 * 100.0
    vff = drive_for(cav, v, df0, i0)

    def run(samples):
        mic = rng.normal(size=samples) * mic_rms   # N rms, white
        t0 = time.perf_counter()
        s = simulate(cav, plant, t_s, np.full(samples, v), vff, beam_current(i0), rf_loop=loop,
                     microphonic_force_n=mic, initial_voltage=v, initial_state=x0)
        return s, time.perf_counter() - t0

    _, t_first = run(1000)                                # compiles, or loads numba's cache
    s, wall = run(n)
    print(f"LLRF CW simulation: {n} samples at T = {t_s * 1e6:g} us, {plant.n_states} mechanical "
          f"states, RF loop closed (kp {gains.kp:.1f}, ki {gains.ki_per_s:.3g} /s, PM "
          f"{gains.phase_margin_deg:.1f} deg, GM {gains.gain_margin_db:.2f} dB)")
    print(f"  first call (compile / cache load) {t_first:7.3f} s")
    print(f"  wall time                         {wall:7.3f} s   (target <= 3 s)")
    print(f"  samples per second                {n / wall:9.3g}")
    print(f"  rms phase error {np.nanstd(s.phase_error_deg):.3e} deg, rms amplitude error "
          f"{np.nanstd(s.amplitude_error_relative):.3e}, rms detuning "
          f"{np.std(s.detuning_hz):.3e} Hz")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main(sys.argv[1:])
