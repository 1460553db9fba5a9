"""``WaveTank-v0``: make a target wave height at the far-field probe with a piston wave maker.

A thin Gymnasium layer over the model interface (:class:`~wavegym.wavemodel.WaveModel`):
the scene is planned as ``wavegym run`` plans it and the model built from the
plan.  :class:`WaveTankEnv` documents the spaces, the reward and the arguments;
``docs/environment.md`` is the full contract, with measured costs.
"""
from __future__ import annotations

import math
import multiprocessing
import os
import sys
import time
from collections.abc import Mapping
from typing import Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..analysis import zero_crossing_waves
from ..errors import SceneError, SimulationDiverged
from ..motion import ControlledMotion
from ..probes import ELEVATION, PRESSURE
from ..theory import G, RHO_WATER, biesel_piston, group_velocity

DEFAULT_CONTROL_INTERVAL = 0.1
DEFAULT_HISTORY = 16
DEFAULT_REWARD_PERIODS = 2.0
#: probe entries of the observation are clipped to +/- this (in units of the largest target's crest)
OBS_PROBE_LIMIT = 10.0
#: the default target range, as fractions of the scene's wave height
DEFAULT_TARGET_FRACTIONS = (0.5, 1.0)
_RESET_OPTIONS = ("target_height", "target_period", "replay")
#: the height measures the reward can score: "rms" (2 sqrt 2 std, the default contract) or
#: "zero_crossing" (mean zero-up-crossing height of the complete waves that have arrived)
REWARDS = ("rms", "zero_crossing")
#: zero-crossing waves shorter than this fraction of the target period are ripples, not waves
RIPPLE_PERIOD_FRACTION = 0.5

#: set in a child forked from a process whose Numba had loaded GNU OpenMP (which cannot run after fork)
_INHERITED_GNU_OPENMP = False


def _note_fork() -> None:
    """In a freshly forked child: did the parent load Numba's OpenMP threading layer?"""
    global _INHERITED_GNU_OPENMP
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    if parallel is None or not getattr(parallel, "_is_initialized", False):
        return
    try:
        import numba

        _INHERITED_GNU_OPENMP = numba.threading_layer() == "omp" and sys.platform.startswith("linux")
    except ValueError:
        pass


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_note_fork)


def in_worker_process() -> bool:
    """True in a process started by multiprocessing (a vector env's worker, SB3's SubprocVecEnv)."""
    return multiprocessing.parent_process() is not None


def _number(name: str, value, *, positive: bool = True) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


class WaveTankEnv(gym.Env):
    """Drive a piston wave maker so the far-field probe sees a target wave height.

    ## Description

    A 2-D wave flume with a piston wave maker at x = 0 and probes along it, as a
    scene describes it (:mod:`wavegym.scene`).  The scene is planned
    (:func:`wavegym.plan.plan`) and the model the plan chooses is built: the
    linear wave-maker tier, the SPH tank, or the coupled tier (the linear tier
    over the tank, SPH in a window; ``info["probe_models"]`` says which reads
    each probe).  Each action sets the target of an
    actuator-limited piston (:class:`~wavegym.motion.ControlledMotion`) for one
    control interval, the model is advanced over it, and the record of the
    far-field probe (the elevation probe farthest from the piston) gives the
    observation and the reward.  The task is to make the wave height there equal
    a target height H* at a target period T*.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the piston's target position as a fraction of
    ``[piston].stroke_limit``; values outside [-1, 1] are clipped, NaN or inf
    raise ValueError.  The piston moves toward the target within the scene's
    velocity and acceleration limits, so |x| <= stroke, |v| <= velocity_limit and
    |a| <= acceleration_limit always.

    ## Observation Space

    ``Box(float32)`` of ``2 * history + 5`` entries (37 by default), H_max being
    the top of the target range (``n = history``):

    | index          | observation                                                                  | scale                 | bounds  |
    |----------------|------------------------------------------------------------------------------|-----------------------|---------|
    | ``0 .. n-1``   | far-field elevation eta, oldest first, the last entry now, one per interval  | eta / (H_max / 2)     | +/-10   |
    | ``n .. 2n-1``  | dynamic pressure p - rho g (h - z) of the pressure probe nearest the gauge   | / (rho g H_max / 2)   | +/-10   |
    | ``2n``         | piston position                                                              | / stroke_limit        | [-1, 1] |
    | ``2n + 1``     | piston velocity                                                              | / velocity_limit      | [-1, 1] |
    | ``2n + 2``     | target height H*                                                             | / H_max               | [0, 1]  |
    | ``2n + 3``     | target period T*                                                             | / the scene's period  | [0, 10] |
    | ``2n + 4``     | current wave-height estimate H (see Rewards)                                 | / H_max               | [0, 10] |

    Probe entries are clipped to +/-10 (ten times the largest target's crest).
    A scene without a pressure probe drops the pressure entries (``n + 5``).

    ## Rewards

    ``r = max(0, 1 - |H - H*| / H*)`` with ``H = 2 sqrt(2) std(eta)`` over the
    last ``reward_periods`` target periods of the far-field record (the height
    of a regular wave of that variance).  ``r = 0`` while ``t < x / sqrt(g h)``:
    before the fastest linear wave can have brought anything from the piston
    to the probe (``info["reward_active"]``).  The probe answers an action about
    ``x / cg(T*)`` later (``info["delay"]``): use a discount factor whose horizon
    spans several times that many steps.

    With ``reward="zero_crossing"`` H is instead the mean zero-up-crossing
    height of the complete waves in that window (waves shorter than half the
    target period are ripples and left out; 0 while there are none), and the
    reward opens at ``t >= x / cg(T*)``, when waves of the target period can
    have arrived: it scores the steady wave height a user measures, not the
    variance of a transient.

    ## Starting State

    Every reset starts at t = 0 from still water (the SPH tank restores its
    settled state, settled once and cached) with the piston at rest at x = 0.
    The target height is drawn uniformly from ``target_height_range`` with the
    env's ``np_random`` (unless fixed by ``target_height`` or the reset option);
    the target period is ``target_period``.  Reset options: ``target_height``
    (m, at most the top of the range), ``target_period`` (s), ``replay`` (a
    record, or None for free control).

    ## Episode End

    * Termination: never (the task has no terminal state).
    * Truncation: at ``episode_seconds`` (whole control intervals), or when the
      SPH simulation diverges: reward 0 and ``info["diverged"]`` = the solver's
      reason.  The registration sets no ``max_episode_steps``.

    ## Arguments

    ``gym.make("WaveTank-v0", **kwargs)``:

    | kwarg                   | default    | meaning                                                                     |
    |-------------------------|------------|-----------------------------------------------------------------------------|
    | ``scene``               | ``None``   | a scene name (``wavegym scenes``), a ``.toml`` path or a Scene; None: the embedded default |
    | ``model``               | ``"auto"`` | ``"sph"``, ``"linear"``, ``"coupled"`` or ``"auto"`` (the planner's choice) |
    | ``backend``             | ``"cpu"``  | SPH backend: ``"cpu"``, ``"cuda"`` or ``"auto"`` (CUDA where there is a GPU, else the CPU) |
    | ``dp``                  | ``None``   | SPH particle spacing override (m); None: the planner's                      |
    | ``control_interval``    | ``0.1``    | s between actions, a whole number of the scene's output samples ([output].dt); solver steps per action follow (as frame_skip) |
    | ``episode_seconds``     | ``None``   | simulated s per episode; None: the planner's duration for the scene, or the replayed record's length; rounded up to whole intervals |
    | ``target_height``       | ``None``   | fixed target wave height H* (m); None: drawn at each reset                  |
    | ``target_height_range`` | ``None``   | (low, high) m; None: 0.5 to 1.0 x the scene's wave height                   |
    | ``target_period``       | ``None``   | wave period T* (s); None: the scene's period                                |
    | ``history``             | ``16``     | probe samples in the observation, one per control interval                  |
    | ``reward_periods``      | ``2.0``    | length of the wave-height window, in target periods                         |
    | ``reward``              | ``"rms"``  | height measure of the reward: ``"rms"`` or ``"zero_crossing"`` (see Rewards) |
    | ``replay``              | ``None``   | a piston record (path or RecordMotion) the piston plays; the action is checked, not applied |
    | ``replay_units``        | ``None``   | ``"m"``/``"mm"`` for a replayed file; None: its header's unit, else m       |
    | ``timing_info``         | ``False``  | put the step's wall time in ``info["wall_time"]`` (off: infos stay deterministic, as ``check_env`` wants) |
    | ``num_threads``         | ``None``   | CPU solver threads; None: one in a worker process (a vector env's), else Numba's default |
    | ``render_mode``         | ``None``   | ``"rgb_array"`` or ``"human"``                                              |

    Every argument is checked before anything is built.  Costs per reset and
    step are measured in ``docs/environment.md``.

    ## Tasks

    ``gym.make("WaveTank-v0", task=...)``: ``"height"`` (this class, the default), ``"sea_state"`` and
    ``"absorb"`` (:mod:`wavegym.env.tasks`, subclasses that keep the probes' and the piston's entries
    and replace the rest of the observation, the reward and the info).

    ## Version History

    * v0: the initial version.  The ``reward`` argument (``"zero_crossing"``) was added
      later without changing the default contract (``"rms"``): default episodes are
      reward for reward the same.  The default scene's SPH numerics (``model="sph"``) are
      coefsound 14, no artificial viscosity and water's laminar viscosity, and a bed pressure
      sensor is read into the fluid and carried onto the bed: SPH observations of the
      default scene differ from those of the solver's defaults (alpha 0.01, coefsound 20) by
      what ``docs/notes/training-numerics.md`` measures; the linear tier's are unchanged.
      A scene without ``[numerics]`` runs the ``wave`` preset (``docs/scenes.md``); the shipped
      scenes' values are unchanged by it.  The bed sensor takes the dynamic pressure's curvature
      over half a depth each side: the default scene's bed reading moves by up to a few per cent
      of its dynamic part; read two smoothing lengths up rather than 2 dp, it reads 0.956 of its own
      wave's instead of 0.917.  The ``task`` argument (``"height"`` by default, unchanged) was added with
      ``"sea_state"`` and ``"absorb"``.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        scene=None,
        model: str = "auto",  # plan.DEFAULT_MODEL (tests/test_cli.py checks they agree)
        backend: str = "cpu",
        control_interval: float = DEFAULT_CONTROL_INTERVAL,
        episode_seconds: Optional[float] = None,
        target_height: Optional[float] = None,
        target_height_range: Optional[tuple] = None,
        target_period: Optional[float] = None,
        history: int = DEFAULT_HISTORY,
        reward_periods: float = DEFAULT_REWARD_PERIODS,
        reward: str = "rms",
        replay=None,
        replay_units: Optional[str] = None,
        dp: Optional[float] = None,
        timing_info: bool = False,
        num_threads: Optional[int] = None,
        render_mode: Optional[str] = None,
    ):
        from ..scene import Scene, load_scene

        # cheap checks first: nothing is built before every argument is known to be good
        self._check_choices(render_mode, model, backend, history, replay_units)
        control_interval = _number("control_interval", control_interval)
        self.reward_periods = _number("reward_periods", reward_periods)
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {', '.join(REWARDS)}, got {reward!r}")
        self.reward_kind = reward
        if episode_seconds is not None:
            episode_seconds = _number("episode_seconds", episode_seconds)
        if dp is not None:
            dp = _number("dp", dp)
        if num_threads is not None and (isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer))
                                        or num_threads < 1):
            raise ValueError(f"num_threads must be None or a positive integer, got {num_threads!r}")
        self.num_threads = None if num_threads is None else int(num_threads)
        self.render_mode = render_mode
        self.timing_info = bool(timing_info)
        self.history = int(history)
        self.replay_units = replay_units

        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.depth = self.scene.depth
        self._set_clock(control_interval)
        self._set_probes()
        self._set_targets(target_height, target_height_range, target_period)
        # a replayed record is read and checked before anything is built
        self._replay = self._prepare_replay(replay) if replay is not None else None
        self._build_model(model, backend, dp, episode_seconds)

        p = self.scene.piston
        self.stroke, self.vmax, self.amax = p.stroke_limit, p.velocity_limit, p.acceleration_limit
        self.motion = ControlledMotion(self.vmax, self.amax, dt_fine=min(0.002, self.control_interval / 4),
                                       stroke_limit=self.stroke)
        #: earliest time the far-field probe can feel the piston (fastest linear wave, sqrt(g h))
        self.t_open = self.gauge.x / math.sqrt(G * self.depth)
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_interval}
        self._set_spaces()

        self.target_height = self.target_height_fixed if self.target_height_fixed is not None else self.height_scale
        self.target_period = self.target_period_default
        self._steps = 0
        self._over = True
        self._diverged = None
        self._last_target = 0.0
        self._human = None
        self._height = 0.0

    # --- construction -------------------------------------------------------------------------
    def _check_choices(self, render_mode, model, backend, history, replay_units) -> None:
        from ..plan import BACKENDS, MODELS

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        if isinstance(history, bool) or not isinstance(history, (int, np.integer)) or history < 1:
            raise ValueError(f"history must be a positive integer (samples), got {history!r}")
        if replay_units not in (None, "m", "mm"):
            raise ValueError(f"replay_units must be None, 'm' or 'mm', got {replay_units!r}")

    def _set_clock(self, control_interval: float) -> None:
        """The control interval as a whole number (``stride``) of the scene's output samples."""
        self.dt_out = self.scene.output.dt
        ratio = control_interval / self.dt_out
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(f"control_interval must be a whole multiple of the scene's output dt {self.dt_out:g} s, "
                             f"got {control_interval!r}")
        self.stride = int(round(ratio))
        self.control_interval = self.stride * self.dt_out

    def _set_probes(self) -> None:
        """The far-field gauge (the farthest elevation probe) and the pressure sensor nearest it."""
        sc = self.scene
        gauges = [p for p in sc.probes if p.kind == ELEVATION]
        if not gauges:
            raise SceneError(f"{sc.source}: the environment needs an elevation probe (none among "
                             f"{[p.name for p in sc.probes]})")
        self.gauge = max(gauges, key=lambda p: p.x)
        sensors = [p for p in sc.probes if p.kind == PRESSURE]
        self.sensor = min(sensors, key=lambda p: (abs(p.x - self.gauge.x), p.z)) if sensors else None
        names = [p.name for p in sc.probes]
        self._j_eta = names.index(self.gauge.name)
        self._j_p = names.index(self.sensor.name) if self.sensor else None

    def _set_targets(self, target_height, target_height_range, target_period) -> None:
        """The default target period, the target range (its top is the observation's height scale)."""
        sc = self.scene
        wave = sc.wave_character()
        self.scene_period = wave.period if wave is not None else None
        self.target_period_default = (_number("target_period", target_period) if target_period is not None
                                      else self.scene_period)
        if self.target_period_default is None:
            raise ValueError(f"scene {sc.name!r} makes no waves: give target_period (s)")
        if target_height_range is not None:
            try:
                lo, hi = (float(v) for v in target_height_range)
            except (TypeError, ValueError):
                raise ValueError(f"target_height_range must be (low, high) in m, got {target_height_range!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
                raise ValueError(f"target_height_range must satisfy 0 < low <= high (m), got {target_height_range!r}")
        elif target_height is not None:
            lo = hi = _number("target_height", target_height)
        elif wave is not None:
            lo, hi = (f * wave.height for f in DEFAULT_TARGET_FRACTIONS)
        else:
            raise ValueError(f"scene {sc.name!r} makes no waves: give target_height or target_height_range (m)")
        self.target_height_fixed = None if target_height is None else _number("target_height", target_height)
        if self.target_height_fixed is not None and not lo <= self.target_height_fixed <= hi:
            raise ValueError(f"target_height {target_height!r} is outside target_height_range ({lo:g}, {hi:g})")
        self.target_range = (lo, hi)
        self.height_scale = hi
        self._check_reachable(hi, self.target_period_default, "the top of the target range")

    def _build_model(self, model: str, backend: str, dp: Optional[float], episode_seconds: Optional[float]) -> None:
        """Plan the scene for the episode's length, as `wavegym run` plans it; the model itself is
        built at the first reset (or the first use of :attr:`model`), so that making the env is cheap
        and runs no solver kernel: a vector env's parent process that only reads the spaces never
        starts a thread pool its forked workers would inherit."""
        from ..plan import plan, planned_duration
        from ..replay import replay_scene

        model_scene = replay_scene(self.scene, self._replay) if self._replay is not None else self.scene
        if episode_seconds is None:
            episode_seconds = self._replay.t_end if self._replay is not None else planned_duration(model_scene)
        self.max_steps = max(1, int(math.ceil(episode_seconds / self.control_interval - 1e-9)))
        self.episode_seconds = self.max_steps * self.control_interval
        self.plan = plan(model_scene, model=model, dp=dp, duration=self.episode_seconds, backend=backend)
        if self.plan.refusal and self.plan.memory_bytes and "memory" in self.plan.refusal:
            raise ValueError(f"WaveTank-v0: the planned {self.plan.tier} model cannot fit: {self.plan.refusal}")
        self._model_scene, self._backend_asked = model_scene, backend
        self._model = None
        self.tier = self.plan.tier
        #: per probe, the tier that reads it (the coupled tier: SPH inside its window, linear outside)
        self._probe_models = dict(self.plan.probe_models)
        self.backend = self.plan.backend
        cfg = self.plan.sph_config
        self._rho, self._g = (float(cfg.rho0), float(cfg.gravity)) if cfg is not None else (RHO_WATER, G)
        self._p_static = (self._rho * self._g * (self.depth - self.sensor.z)) if self.sensor else 0.0

    @property
    def steps_taken(self) -> int:
        """Control intervals stepped in this episode."""
        return self._steps

    @property
    def next_step_end(self) -> float:
        """The simulated time (s) the next step ends at: where a controller's next target applies."""
        return (self._steps + 1) * self.control_interval

    def gauge_series(self) -> tuple:
        """(t, eta) of the far-field gauge over the episode so far, every output sample."""
        t, v = self.model.samples()
        return t, v[:, self._j_eta]

    def solver_threads(self) -> int:
        """Threads the CPU solver runs on in this process (Numba's count; 1 for the linear tier)."""
        if self.tier != "sph" or self.backend != "cpu":
            return 1
        self.model  # noqa: B018  (built, so its thread count is set)
        import numba

        return int(numba.get_num_threads())

    @property
    def model(self):
        """The WaveModel the plan describes (built on first use)."""
        if self._model is None:
            self._model = self._make_model()
        return self._model

    def _make_model(self):
        from ..plan import build_model

        if self.plan.tier in ("sph", "coupled") and self.plan.backend == "cpu":
            self._prepare_cpu_threads()
        try:
            model = build_model(self.plan, self._model_scene)
        except ValueError:
            if self._backend_asked != "auto" or self.plan.backend == "cpu":
                raise
            self._prepare_cpu_threads()
            model = build_model(self.plan, self._model_scene, backend="cpu")  # a tank without that backend
        self.backend = getattr(model, "backend", "cpu")
        return model

    def _prepare_cpu_threads(self) -> None:
        """The CPU solver's threads: ``num_threads``, else one in a worker process (N envs on N
        cores), else Numba's default; and a clear error where the threads cannot start."""
        if _INHERITED_GNU_OPENMP:
            raise RuntimeError(
                "WaveTank-v0: this process was forked from one that had already run SPH kernels with GNU "
                "OpenMP, which cannot run after fork(); make the envs before running SPH in the parent, use "
                "context='spawn' or 'forkserver' (AsyncVectorEnv) / start_method='forkserver' (SubprocVecEnv), "
                "or set NUMBA_THREADING_LAYER=workqueue")
        n = self.num_threads if self.num_threads is not None else (1 if in_worker_process() else None)
        if n is not None:
            import numba

            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))

    def _set_spaces(self) -> None:
        n = self.history
        n_p = n if self.sensor else 0
        self._n_p = n_p
        task_low, task_high = self._task_bounds()
        low = np.concatenate([np.full(n + n_p, -OBS_PROBE_LIMIT), [-1.0, -1.0], task_low]).astype(np.float32)
        high = np.concatenate([np.full(n + n_p, OBS_PROBE_LIMIT), [1.0, 1.0], task_high]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    # --- helpers ------------------------------------------------------------------------
    def _check_reachable(self, height: float, period: float, what: str) -> None:
        """Refuse a target the piston cannot make (first-order Biesel, stroke/velocity/acceleration)."""
        p = self.scene.piston
        omega = 2 * math.pi / period
        amp = min(p.stroke_limit, p.velocity_limit / omega, p.acceleration_limit / omega ** 2)
        reach = 2.0 * amp * float(biesel_piston(period, self.depth))
        if height > reach:
            raise ValueError(f"{what} H = {height:g} m at T = {period:g} s is beyond what the piston can make: "
                             f"at most {reach:.4g} m (Biesel, piston amplitude {amp * 1e3:.3g} mm within its "
                             f"stroke, velocity and acceleration limits)")

    def _prepare_replay(self, replay):
        from ..replay import prepare_record

        return prepare_record(replay, self.scene.piston, units=self.replay_units)

    @property
    def replaying(self) -> bool:
        return self._replay is not None

    @property
    def t_reward(self) -> float:
        """Time (s) from which the reward is paid: x / sqrt(g h) ("rms"), x / cg(T*) ("zero_crossing")."""
        return self.delay if self.reward_kind == "zero_crossing" else self.t_open

    @property
    def delay(self) -> float:
        """Time (s) a wave train of the target period takes from the piston to the far-field probe."""
        return self.gauge.x / float(group_velocity(self.target_period, self.depth))

    # --- Gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options must be None or a dict of reset options ({', '.join(_RESET_OPTIONS)}), "
                             f"got {type(options).__name__} {options!r}")
        options = dict(options or {})
        unknown = sorted(map(repr, set(options) - set(self.reset_options)))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; known: {', '.join(self.reset_options)}")
        self._draw_targets(options)
        if "replay" in options:
            rec = options["replay"]
            self._replay = None if rec is None or rec is False else self._prepare_replay(rec)

        wall0 = time.perf_counter()
        self.model.reset()
        self.motion.reset()
        self.model.set_motion(self._replay.motion if self._replay is not None else self.motion)
        self.model.advance(0.0)  # the t = 0 sample
        wall = time.perf_counter() - wall0
        self._steps = 0
        self._over = False
        self._diverged = None
        self._last_target = 0.0
        obs = self._observe()
        info = self._info(wall)
        if self._replay is not None:
            from ..replay import length_note

            notes = list(self._replay.notes)
            more = length_note(self._replay, self.episode_seconds)
            if more:
                notes.append(more)
            info["replay_notes"] = notes
        if self.render_mode == "human":
            self._render_human()
        return obs, info

    def _draw_targets(self, options: dict) -> None:
        """The episode's target wave: the reset options', the fixed one, or drawn from the range."""
        period = self.target_period_default
        if options.get("target_period") is not None:
            period = _number("options['target_period']", options["target_period"])
        lo, hi = self.target_range
        if options.get("target_height") is not None:
            height = _number("options['target_height']", options["target_height"])
            if height > hi * (1 + 1e-9):
                raise ValueError(f"options['target_height'] = {height:g} m is above the top of target_height_range "
                                 f"{hi:g} m (the observation's height scale); widen target_height_range")
        elif self.target_height_fixed is not None:
            height = self.target_height_fixed
        else:
            height = float(self.np_random.uniform(lo, hi))
        self._check_reachable(height, period, "the target")
        self.target_height, self.target_period = height, period

    def step(self, action):
        if self._over:
            if self._diverged is not None:
                raise RuntimeError(f"the simulation diverged ({self._diverged}): call reset() before step()")
            if self._steps:
                raise RuntimeError(f"the episode is over (truncated at t = {self.episode_seconds:g} s): "
                                   "call reset() before step()")
            raise RuntimeError("call reset() before step()")
        a = self._check_action(action)
        t0 = self._steps * self.control_interval
        t1 = (self._steps + 1) * self.control_interval
        if self._replay is None:
            self._last_target = a * self.stroke
            self.motion.command(self._last_target, t0, t1)
        wall0 = time.perf_counter()
        try:
            self.model.advance(t1)
        except SimulationDiverged as e:
            self._diverged = e.reason
        wall = time.perf_counter() - wall0
        self._steps += 1
        truncated = self._diverged is not None or self._steps >= self.max_steps
        self._over = truncated
        obs = self._observe()
        active = self._diverged is None and self.model.time >= self.t_reward - 1e-9
        reward = self._task_reward() if active else 0.0
        info = self._info(wall)
        if self._diverged is not None:
            info["diverged"] = self._diverged
        if truncated:
            info.update(self._episode_summary())
        if self.render_mode == "human":
            self._render_human()
        return obs, float(reward), False, bool(truncated), info

    def _check_action(self, action) -> float:
        try:
            a = np.asarray(action)
        except (TypeError, ValueError):
            a = None
        # real numbers only: a string, a complex number, a boolean or None is a caller's mistake
        if a is None or a.dtype.kind not in "iuf":
            raise ValueError(f"action must be a real number in [-1, 1] (the piston target / stroke limit), "
                             f"got {type(action).__name__} {action!r}")
        a = a.astype(np.float64)
        if a.size != 1:
            raise ValueError(f"action must hold one number (shape (1,)), got shape {a.shape}: {action!r}")
        v = float(a.reshape(-1)[0])
        if not math.isfinite(v):
            raise ValueError(f"action {v!r} is not finite: the piston target must be a number in [-1, 1]")
        return min(1.0, max(-1.0, v))

    # --- observation, height, info ----------------------------------------------------------
    def _observe(self) -> np.ndarray:
        t, v = self.model.samples()
        last = len(t) - 1
        idx = np.maximum(last - self.stride * np.arange(self.history - 1, -1, -1), 0)
        eta_scale = 0.5 * self.height_scale
        parts = [v[idx, self._j_eta] / eta_scale]
        if self.sensor is not None:
            parts.append((v[idx, self._j_p] - self._p_static) / (self._rho * self._g * eta_scale))
        probes = np.clip(np.concatenate(parts), -OBS_PROBE_LIMIT, OBS_PROBE_LIMIT)
        tn = float(t[last])
        self._t_obs = tn
        x = float(self.motion_source.position(tn))
        u = float(self.motion_source.velocity(tn))
        piston = np.array([np.clip(x / self.stroke, -1, 1), np.clip(u / self.vmax, -1, 1)])
        return np.concatenate([probes, piston, self._task_observation(t, v)]).astype(np.float32)

    # --- the task: make a regular wave of height H* (subclasses in tasks.py pose others) ------
    #: the options reset() takes
    reset_options = _RESET_OPTIONS

    def _task_bounds(self) -> tuple[list, list]:
        """Bounds of the observation's task entries (after the piston's)."""
        return [0.0, 0.0, 0.0], [1.0, 10.0, OBS_PROBE_LIMIT]

    def _task_observation(self, t: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The task's entries: H* / H_max, T* / T_scene, the current height estimate / H_max."""
        last = len(t) - 1
        window = max(2, int(round(self.reward_periods * self.target_period / self.dt_out)))
        eta_w = v[max(0, last + 1 - window):, self._j_eta]
        if self.reward_kind == "zero_crossing":
            self._height = self._zero_crossing_height(t[max(0, last + 1 - window):], eta_w)
        else:
            self._height = 2.0 * math.sqrt(2.0) * float(np.std(eta_w)) if eta_w.size > 1 else 0.0
        return np.array([np.clip(self.target_height / self.height_scale, 0, 1),
                         np.clip(self.target_period / (self.scene_period or self.target_period_default), 0, 10),
                         np.clip(self._height / self.height_scale, 0, OBS_PROBE_LIMIT)])

    def _task_reward(self) -> float:
        return max(0.0, 1.0 - abs(self._height - self.target_height) / self.target_height)

    def _task_info(self) -> dict:
        return {"wave_height": float(self._height), "target_height": float(self.target_height),
                "target_period": float(self.target_period), "delay": float(self.delay)}

    def _episode_summary(self) -> dict:
        """What the last step of an episode adds to its info (nothing for this task)."""
        return {}

    def _zero_crossing_height(self, t: np.ndarray, eta: np.ndarray) -> float:
        """Mean zero-up-crossing height of the complete waves (not ripples) in the window; 0 if none."""
        if eta.size < 4:
            return 0.0
        waves = zero_crossing_waves(t, eta, "up")
        h = waves.height[waves.period > RIPPLE_PERIOD_FRACTION * self.target_period]
        return float(np.mean(h)) if h.size else 0.0

    @property
    def motion_source(self):
        return self._replay.motion if self._replay is not None else self.motion

    @property
    def wave_height(self) -> float:
        """The current wave-height estimate at the far-field probe (m)."""
        return self._height

    def _info(self, wall: float) -> dict:
        info = {
            "time": float(self.model.time),
            "particles": int(self.model.n_particles),
            "piston_position": float(self.motion_source.position(self.model.time)),
            "piston_velocity": float(self.motion_source.velocity(self.model.time)),
            "piston_target": float(self._last_target),
            "reward_active": bool(self.model.time >= self.t_reward - 1e-9),
            "tier": self.tier,
            "probe_models": dict(self._probe_models),
            "replay": self._replay is not None,
            **self._task_info(),
        }
        if self.timing_info:
            info["wall_time"] = float(wall)
        return info

    # --- rendering --------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; make the env with render_mode='rgb_array'")
            return None
        if self.render_mode == "rgb_array":
            return self._frame()
        self._render_human()
        return None

    def _frame(self) -> np.ndarray:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8, 4.5), dpi=80)
        canvas = FigureCanvasAgg(fig)
        ax_tank, ax_series = fig.subplots(2, 1, gridspec_kw={"height_ratios": [1.1, 1]})
        h = self.depth
        x_pist = float(self.motion_source.position(self.model.time))
        if hasattr(self.model, "particles"):
            parts = self.model.particles()
            fl = parts["fluid"]
            ax_tank.scatter(parts["x"][~fl], parts["z"][~fl], s=1, c="0.6", linewidths=0)
            sc = ax_tank.scatter(parts["x"][fl], parts["z"][fl], s=1.5, c=parts["p"][fl], cmap="viridis",
                                 linewidths=0)
            fig.colorbar(sc, ax=ax_tank, label="p (Pa)", fraction=0.04, pad=0.01)
            x_max = float(parts["x"].max())
        else:
            x_max = max(p.x for p in self.scene.probes) * 1.15
            ax_tank.fill_between([x_pist, x_max], 0, h, color="tab:blue", alpha=0.25, lw=0)
        t, v = self.model.samples()
        for p in self.scene.probes:
            j = [q.name for q in self.scene.probes].index(p.name)
            if p.kind == ELEVATION:
                ax_tank.axvline(p.x, color="tab:red", lw=0.8, ls="--")
                ax_tank.plot([p.x], [h + v[-1, j]], "v", color="tab:red", ms=6)
            else:
                ax_tank.plot([p.x], [p.z], "s", color="tab:orange", ms=5)
        ax_tank.axvline(x_pist, color="k", lw=2)
        ax_tank.set_xlim(min(-self.stroke, x_pist) - 0.05, x_max)
        ax_tank.set_ylim(-0.05 * h, 1.6 * h)
        ax_tank.set_ylabel("z (m)")
        ax_tank.set_title(f"{self.scene.name} ({self.tier}): t = {self.model.time:.2f} s, "
                          f"H = {self._height * 1e3:.1f} mm, target {self.target_height * 1e3:.1f} mm", fontsize=9)
        span = max(10.0, 3 * self.delay)
        keep = t >= t[-1] - span
        ax_series.plot(t[keep], v[keep, self._j_eta] * 1e3, color="tab:blue", lw=1, label=f"{self.gauge.name}: elevation")
        if self.sensor is not None:
            head = (v[keep, self._j_p] - self._p_static) / (self._rho * self._g) * 1e3
            ax_series.plot(t[keep], head, color="tab:orange", lw=0.8, label=f"{self.sensor.name}: (p - rho g (h - z)) / rho g")
        for s in (-0.5, 0.5):
            ax_series.axhline(s * self.target_height * 1e3, color="tab:green", lw=0.8, ls=":")
        ax_series.axvline(self.t_open, color="0.5", lw=0.8, ls="--")
        ax_series.set_xlabel("t (s)")
        ax_series.set_ylabel("mm")
        ax_series.legend(loc="upper left", fontsize=7)
        fig.tight_layout()
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def _render_human(self) -> None:
        import matplotlib.pyplot as plt

        frame = self._frame()
        if self._human is None:
            fig, ax = plt.subplots(figsize=(8, 4.5))
            ax.axis("off")
            self._human = (fig, ax.imshow(frame))
        else:
            self._human[1].set_data(frame)
        fig = self._human[0]
        fig.canvas.draw_idle()
        if plt.get_backend().lower() != "agg":
            plt.pause(1e-3)

    def close(self):
        if self._human is not None:
            import matplotlib.pyplot as plt

            plt.close(self._human[0])
            self._human = None
        super().close()
