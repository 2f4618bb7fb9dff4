"""Phase ``vascular_tone``: a vasodilator signal produced by the local O2 deficit (and optionally by a
drop of the vessels' transmural pressure) that opens the micro-vessels: k_b → k_b·f(s).

The structure (a dimensionless metabolic signal with O2-dependent production and first-order
washout, acting on the vessels' conductance, plus an optional myogenic drive) follows the
theoretical autoregulation models of Carlson, Arciero & Secomb (2008, Am J Physiol Heart Circ
Physiol 295:H1572) and Arciero, Carlson & Secomb (2008, Am J Physiol Heart Circ Physiol
294:H1562). The value ranges are those of post-occlusive reactive hyperaemia (PORH) in skin
measured by laser-Doppler flowmetry: a peak 2–10 times the baseline flux within 5–15 s of the
release that decays over 30–120 s (Roustit & Cracowski 2012, Microcirculation 19:47;
Cracowski et al. 2006, Trends Pharmacol Sci 27:503; Rosenberry & Nelson 2020, Am J Physiol
Regul Integr Comp Physiol 318:R605), and dermal pO2 25–45 mmHg at rest. No value below is a
fit: the defaults are mid-range and are meant to be calibrated
(scenarios/calibrations/phalanx_all_tone.toml).
"""

from __future__ import annotations

from functools import partial

import ufl

from poroframe.core import InternalVariable, Output, Parameter, Phase, PhaseType, StateQuantity, hookimpl

from poroframe_builtins.oxygen import MASS_FRACTION_PER_MMHG   # β: ω = β·pO2 (Henry's law, 37 °C)

LAWS = {
    "linear": lambda g, s: 1 + g * s,          # f(s) = 1 + g·s
    "exponential": lambda g, s: ufl.exp(g * s),  # f(s) = exp(g·s)
}

PARAMETERS = (
    Parameter("gain", "-", 3.0, "tone gain g in k_b → k_b·f(s): f = 1 + g·s or exp(g·s); g = 0 is the "
              "model without tone (PORH peaks of 2-10 x baseline: g ≈ 1-9 for the linear law)",
              float, 0.0, 100.0),
    Parameter("time_constant", "s", 30.0, "washout time constant τ of the signal (PORH decay "
              "10-120 s)", float, 0.0, 1e5, open_minimum=True),
    Parameter("reference_pO2", "mmHg", 30.0, "pO2 P_ref below which the O2 deficit produces the "
              "signal (dermal pO2 at rest 25-45 mmHg)", float, 0.0, 760.0, open_minimum=True),
    Parameter("law", "-", "linear", "permeability factor f(s)", str, choices=tuple(LAWS)),
    Parameter("myogenic_gain", "1/Pa", 0.0, "c_m: signal drive per Pa of transmural pressure "
              "below the reference (0: no myogenic term; of order 1/(1-5 kPa) when on)",
              float, 0.0, 1.0),
    Parameter("myogenic_reference", "Pa", 2000.0, "reference transmural pressure Π_ref = p_b − p_s "
              "of the micro-vessels (capillary transmural 1-4 kPa)", float),
    Parameter("initial_signal", "-", 0.0, "s at the start (0: no vasodilation)", float, 0.0, None),
    Parameter("openness_exponent", "-", 0.0, "m: the dilation acts on the open vessels only, "
              "g·s → g·s·min(1, ε_b/ε_open)^m (0: on every vessel, compressed or not)", float, 0.0, 8.0),
    Parameter("open_porosity", "-", 0.08, "ε_open: the vascular porosity of a fully open vessel "
              "bed in the openness gate (the shipped phalanx scenarios' initial ε_b0)", float, 0.0, 1.0,
              open_minimum=True),
)

OMEGA = "oxygen.mass_fraction"
SOLID_PRESSURE = "interstitium.solid_pressure"
MOBILITY = "vascular.mobility"
SIGNAL = "vascular_tone.signal"
POROSITY = "vascular.porosity"
FACTOR = "vascular.permeability_factor"      # used by the vascular phase's mobility when provided


def deficit(omega, reference_pO2: float):
    """D = max(0, 1 − pO2/P_ref) ∈ [0, 1], pO2 = ω/β [mmHg]."""
    return ufl.max_value(0.0, 1.0 - omega / (MASS_FRACTION_PER_MMHG * reference_pO2))


def myogenic(p, s):
    """M = c_m·max(0, Π_ref − (p_b − p_s)) [-]."""
    transmural = s.field("p_b") - s.quantity(SOLID_PRESSURE)
    return p["myogenic_gain"] * ufl.max_value(0.0, p["myogenic_reference"] - transmural)


def drive(p, s):
    """D + M, the signal's equilibrium value at the current state."""
    d = deficit(s.quantity(OMEGA), p["reference_pO2"])
    return d + myogenic(p, s) if p["myogenic_gain"] > 0 else d


def update(p, s):
    """Backward Euler of τ ds/dt = D + M − s over the step just converged:
    s_{n+1} = (s_n + (Δt/τ)(D + M)_{n+1}) / (1 + Δt/τ)."""
    r = s.measures.dt / p["time_constant"]
    return (s.field("tone_signal") + r * drive(p, s)) / (1 + r)


def factor(p, s):
    """f(g·s·G): the law of the gated signal, G = min(1, ε_b/ε_open)^m (G ≡ 1 for m = 0: then the
    form is that of the ungated model, exactly)."""
    signal = s.quantity(SIGNAL)
    if p["openness_exponent"] > 0:
        signal = signal * ufl.min_value(1.0, s.quantity(POROSITY) / p["open_porosity"]) ** p["openness_exponent"]
    return LAWS[p["law"]](p["gain"], signal)


def effective_mobility(s):
    """k_b f(s)/μ_b, its mean diagonal if anisotropic."""
    m = s.quantity(MOBILITY)
    return m if len(ufl.shape(m)) == 0 else ufl.tr(m) / s.measures.gdim


def build(parameters, laws) -> Phase:
    """The vascular tone (no unknown of its own: an internal variable and a state quantity).

    Signal s [-], dimensionless, stored per cell (discontinuous P0) between steps::

        τ ds/dt = D(ω) + M(p_b − p_s) − s,                   s(0) = s_0
        D = max(0, 1 − pO2/P_ref),  pO2 = ω/β                O2 deficit, ∈ [0, 1]
        M = c_m · max(0, Π_ref − (p_b − p_s))                myogenic drive (optional, c_m = 0: off)
        k_b → f·k_b,  f = 1 + g·s·G  (law "linear")  or  exp(g·s·G)  (law "exponential")
        G = min(1, ε_b/ε_open)^m                             openness gate (m = 0: G = 1)

    with ω the O2 mass fraction of the oxygen phase, β = 4.45e-8 per mmHg (Henry's law, the oxygen
    phase's conversion), p_b the blood pressure and p_s the solid pressure. s relaxes to the
    deficit with the time constant τ: it grows during an occlusion, while the tissue's pO2 is
    below P_ref, and is washed out after the release, when the pO2 has recovered; the factor
    f(s) then opens the vessels (the post-occlusive reactive hyperaemia). With m > 0 the dilation
    acts on open vessels only: a vessel compressed to ε_b ≪ ε_open by the load carries no more flow
    for being dilated, so the signal built during an occlusion shows after the release (with
    m = 0, f multiplies the flux of the compressed bed as well and raises the ischaemic plateaus
    with the peaks: benchmarks/results/calibration_compare.md). Time scheme: backward
    Euler, order 1, s_{n+1} = (s_n + (Δt/τ)(D + M)_{n+1})/(1 + Δt/τ), evaluated after each
    converged step from its ω, p_b, p_s (unconditionally stable, s stays in [0, max(s_0, D + M)]).
    The blood flow of a step sees the signal of the last converged step (f(s_n)): the coupling is
    lagged by one step, also first order, and it leaves the Newton Jacobian unchanged (with m > 0
    the gate's ε_b is the current iterate's: it enters the Jacobian).

    Parameters [unit] (default; physiological range; source in the module docstring):
    ``gain`` g [-] (3; 1–9 for PORH peaks of 2–10 x baseline; g = 0: the model without tone,
    exactly: f ≡ 1), ``time_constant`` τ [s] (30; 10–120), ``reference_pO2`` P_ref [mmHg] (30;
    25–45), ``law`` (linear), ``myogenic_gain`` c_m [1/Pa] (0; 0–1e-3), ``myogenic_reference``
    Π_ref [Pa] (2000; 1000–4000), ``initial_signal`` s_0 [-] (0), ``openness_exponent`` m [-]
    (0; 0–8), ``open_porosity`` ε_open [-] (0.08; the open bed's ε_b, about ε_b0).

    Requires the oxygen phase (``oxygen.mass_fraction``) and the vascular phase
    (``vascular.mobility``; with c_m > 0 also ``interstitium.solid_pressure``); provides
    ``vascular_tone.signal`` and ``vascular.permeability_factor`` = f(s), which the vascular phase
    multiplies into its mobility k_b/μ_b (so into the blood flux, its mass balance and the
    mixture's). The O2 equation is untouched: its supply h_v·ε_b·(ω_b − ω) depends on the
    porosity ε_b, not on k_b. Outputs: ``tone_factor`` f(s) [-] and ``k_b_tone`` k_b·f(s)/μ_b
    [m²/(Pa s)]; the internal variable ``tone_signal`` [-] can be probed.
    """
    p = parameters
    requires = (OMEGA,) + ((SOLID_PRESSURE,) if p["myogenic_gain"] > 0 else ())
    return Phase(
        name="vascular_tone",
        quantities=(
            StateQuantity(SIGNAL, lambda s: s.field("tone_signal"), "-", "vasodilator signal s"),
            StateQuantity(FACTOR, partial(factor, p), "-", "permeability factor f(s)",
                          requires=(SIGNAL,) + ((POROSITY,) if p["openness_exponent"] > 0 else ())),
        ),
        internal=(InternalVariable("tone_signal", "-", "vasodilator signal s (backward Euler of its ODE)",
                                   p["initial_signal"], partial(update, p), SIGNAL, requires=requires),),
        outputs=(
            Output("tone_factor", lambda s: s.quantity(FACTOR), "-", "permeability factor f(s)",
                   requires=(FACTOR,)),
            Output("k_b_tone", effective_mobility, "m^2/(Pa s)", "vascular mobility k_b·f(s)/μ_b with the "
                   "tone (mean diagonal if anisotropic)", requires=(MOBILITY,)),
        ),
        parameters=parameters,
    )


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("vascular_tone", "oxygen-driven vascular tone: a vasodilator signal from the O2 "
                       "deficit that scales the vascular permeability (reactive hyperaemia)",
                       PARAMETERS, build))

