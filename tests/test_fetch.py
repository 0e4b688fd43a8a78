"""Fetch sparse-reward tasks (gymnasium-robotics -v4) through sb3_robust's entry points and its mujoco >= 3.12 fix."""

import os
import subprocess
import sys
import textwrap
import warnings

import pytest

gymnasium_robotics = pytest.importorskip("gymnasium_robotics")

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium_robotics.utils import mujoco_utils  # noqa: E402
from packaging.version import Version  # noqa: E402
from stable_baselines3 import TD3, HerReplayBuffer  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import SubprocVecEnv  # noqa: E402

import sb3_robust  # noqa: E402
from sb3_robust.envs import fetch  # noqa: E402
from sb3_robust.envs.fetch import FETCH_ENTRY_POINTS, apply_mujoco_joint_type_fix, make_fetch_reach  # noqa: E402

FETCH_IDS = list(FETCH_ENTRY_POINTS)
ACCESSORS = ["set_joint_qpos", "set_joint_qvel", "get_joint_qpos", "get_joint_qvel"]
TIMEOUT = 120

#: One joint of each type, with distinct qpos / qvel addresses
JOINTS_XML = """
<mujoco>
  <worldbody>
    <body name="free_body"><freejoint name="free"/><geom size="0.1"/></body>
    <body name="ball_body" pos="1 0 0"><joint name="ball" type="ball"/><geom size="0.1"/></body>
    <body name="arm" pos="2 0 0">
      <joint name="hinge" type="hinge"/>
      <joint name="slide" type="slide"/>
      <geom size="0.1"/>
    </body>
  </worldbody>
</mujoco>
"""


def _sparse(reward) -> bool:
    return bool(np.all(np.isin(np.asarray(reward), (-1.0, 0.0))))


def _original(function):
    """gymnasium-robotics' own accessor, under our wrapper if the fix replaced it."""
    return getattr(function, "__wrapped__", function)


def test_ids_resolve_through_our_entry_points():
    for env_id, entry_point in FETCH_ENTRY_POINTS.items():
        spec = gym.spec(env_id)
        assert spec.entry_point == entry_point
        assert spec.max_episode_steps == 50  # gymnasium-robotics' time limit, kept
        assert spec.kwargs == {"reward_type": "sparse"}


def test_register_envs_is_idempotent_and_quiet():
    before = {env_id: gym.spec(env_id) for env_id in FETCH_IDS}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium warns through `warnings` when an id is overridden
        sb3_robust.register_envs()
        import gymnasium_robotics  # noqa: F401  (already imported: cannot re-register its own entry points)
    assert {env_id: gym.spec(env_id) for env_id in FETCH_IDS} == before
    assert "DoubleIntegrator-v0" in gym.registry


@pytest.mark.parametrize("env_id", FETCH_IDS)
def test_fetch_env_resets_and_steps(env_id):
    env = gym.make(env_id)
    assert isinstance(env.observation_space, spaces.Dict)
    assert set(env.observation_space.spaces) == {"observation", "achieved_goal", "desired_goal"}
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert obs["achieved_goal"].shape == obs["desired_goal"].shape == (3,)
    env.action_space.seed(0)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert _sparse(reward), reward
        assert "is_success" in info
        assert info["is_success"] in (0.0, 1.0)
        assert reward == -(1.0 - info["is_success"])  # sparse: 0 exactly on success
        assert reward == env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        assert not terminated and not truncated
    env.close()


def test_time_limit_and_dense_reward_kwarg():
    env = gym.make("FetchReach-v4", reward_type="dense")
    env.reset(seed=0)
    for step in range(1, 51):
        _, reward, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
        assert not terminated
        assert truncated == (step == 50)
    assert reward < 0 and not _sparse(reward)  # minus the distance to the goal
    env.close()


@pytest.mark.parametrize("env_id", FETCH_IDS)
def test_check_env(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Fetch's Box observations are unbounded, as gymnasium-robotics defines them
        warnings.filterwarnings("ignore", message=r".*A Box observation space (minimum|maximum) value is .*infinity")
        # the render check would open a "human" (GLFW) window: there is no display here
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_compute_reward_is_batched():
    """HER relabels whole batches: compute_reward(achieved (B, 3), desired (B, 3), infos) -> (B,)."""
    env = gym.make("FetchReach-v4").unwrapped
    rng = np.random.default_rng(0)
    achieved = rng.uniform(1.0, 1.5, size=(6, 3))
    desired = achieved.copy()
    desired[1] += [0.04, 0.0, 0.0]  # within the 5 cm threshold: success
    desired[3:] += [0.0, 0.3, 0.0]  # 30 cm away: failure
    expected = np.array([0.0, 0.0, 0.0, -1.0, -1.0, -1.0], dtype=np.float32)
    for infos in (None, np.array([{} for _ in range(6)])):  # SB3's HerReplayBuffer passes an array of dicts
        reward = env.compute_reward(achieved, desired, infos)
        assert reward.shape == (6,)
        np.testing.assert_array_equal(reward, expected)
    # one transition at a time agrees with the batch
    assert [env.compute_reward(a, d, {}) for a, d in zip(achieved, desired, strict=True)] == list(expected)
    env.close()


@pytest.mark.parametrize("algo_name", ["TD3", "ActionRobustDDPG", "GamidTD3", "AEAP"])
def test_her_run_logs_success_rate(algo_name, tmp_path):
    """Every off-policy algorithm of ours (and SB3's TD3) trains on FetchReach-v4 with HER (the relabelled rewards use
    compute_reward) and logs the success rate."""
    from stable_baselines3.common.logger import configure

    algo = TD3 if algo_name == "TD3" else getattr(sb3_robust, algo_name)
    model = algo(
        "MultiInputPolicy",
        gym.make("FetchReach-v4"),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
        learning_starts=50,
        batch_size=32,
        policy_kwargs=dict(net_arch=[16]),
        seed=0,
    )
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(150, log_interval=1)  # three 50-step episodes, logs after each
    model.logger.close()
    progress = np.genfromtxt(tmp_path / "progress.csv", delimiter=",", names=True, deletechars="")
    assert "rollout/success_rate" in progress.dtype.names
    rates = np.atleast_1d(progress["rollout/success_rate"])
    assert len(rates) == 3 and np.all((rates >= 0) & (rates <= 1))
    assert model._n_updates > 0
    sample = model.replay_buffer.sample(32)
    assert _sparse(sample.rewards.numpy())
    assert set(sample.observations) == {"observation", "achieved_goal", "desired_goal"}


# --- the mujoco >= 3.12 fix -------------------------------------------------------------------------------------


def _fails_on_scalar_joints(function, name):
    model = mujoco.MjModel.from_xml_string(JOINTS_XML)
    data = mujoco.MjData(model)
    args = (0.0,) if name.startswith("set") else ()
    try:
        function(model, data, "hinge", *args)
    except AssertionError:
        return True
    return False


@pytest.mark.parametrize("name", ACCESSORS)
def test_fix_is_applied_only_where_needed(name):
    """An accessor is replaced exactly when gymnasium-robotics' own one fails on a hinge joint."""
    apply_mujoco_joint_type_fix()
    function = getattr(mujoco_utils, name)
    original = _original(function)
    needed = _fails_on_scalar_joints(original, name)
    assert (function is not original) == needed
    if Version(mujoco.__version__) < Version("3.12"):
        assert not needed  # the bug needs mujoco >= 3.12: the fix disables itself
    elif Version(gymnasium_robotics.__version__) <= Version("1.4.2"):
        assert needed  # the released code compares enum == np.int32
    assert not _fails_on_scalar_joints(function, name)


def test_fix_is_idempotent():
    apply_mujoco_joint_type_fix()
    functions = [getattr(mujoco_utils, name) for name in ACCESSORS]
    assert apply_mujoco_joint_type_fix() == ()
    assert apply_mujoco_joint_type_fix() == ()
    assert [getattr(mujoco_utils, name) for name in ACCESSORS] == functions
    for function in functions:  # never a wrapper around a wrapper
        assert _original(function) is _original(_original(function))


def test_fix_leaves_working_functions_alone(monkeypatch):
    """A gymnasium-robotics that handles the enum (as upstream's fix does) is left as it is."""

    def handles_the_enum(name):
        def accessor(model, data, joint, *value):
            joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            if int(model.jnt_type[joint_id]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise AssertionError("only scalar joints in this stand-in")
            return None if value else np.zeros(1)

        accessor.__name__ = name
        return accessor

    working = {name: handles_the_enum(name) for name in ACCESSORS}
    for name, accessor in working.items():
        monkeypatch.setattr(mujoco_utils, name, accessor)
    assert apply_mujoco_joint_type_fix() == ()
    assert {name: getattr(mujoco_utils, name) for name in ACCESSORS} == working


def test_fix_replaces_a_failing_function_once(monkeypatch):
    """A stand-in with the bug (an assert on hinge joints) is replaced, once, and the wrapper keeps other joints."""
    calls = []

    def broken_get_joint_qpos(model, data, name):
        calls.append(name)
        joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if model.jnt_type[joint_id] != mujoco.mjtJoint.mjJNT_FREE:
            raise AssertionError
        return np.full(7, 7.0)

    monkeypatch.setattr(mujoco_utils, "get_joint_qpos", broken_get_joint_qpos)
    assert apply_mujoco_joint_type_fix() == ("get_joint_qpos",)
    fixed = mujoco_utils.get_joint_qpos
    assert fixed.__wrapped__ is broken_get_joint_qpos
    assert apply_mujoco_joint_type_fix() == ()
    assert mujoco_utils.get_joint_qpos is fixed

    model = mujoco.MjModel.from_xml_string(JOINTS_XML)
    data = mujoco.MjData(model)
    calls.clear()
    np.testing.assert_array_equal(fixed(model, data, "free"), np.full(7, 7.0))  # handed to the original
    assert calls == ["free"]
    assert fixed(model, data, "hinge").shape == (1,)  # handled by the wrapper
    assert calls == ["free"]


def test_fixed_accessors_read_and_write_every_joint_type():
    apply_mujoco_joint_type_fix()
    model = mujoco.MjModel.from_xml_string(JOINTS_XML)
    data = mujoco.MjData(model)
    for joint, value in (("hinge", 0.25), ("slide", -0.5)):
        joint_id = model.joint(joint).id
        mujoco_utils.set_joint_qpos(model, data, joint, value)
        mujoco_utils.set_joint_qvel(model, data, joint, 2 * value)
        assert data.qpos[model.jnt_qposadr[joint_id]] == value
        assert data.qvel[model.jnt_dofadr[joint_id]] == 2 * value
        np.testing.assert_array_equal(mujoco_utils.get_joint_qpos(model, data, joint), [value])
        np.testing.assert_array_equal(mujoco_utils.get_joint_qvel(model, data, joint), [2 * value])
        # a copy, as gymnasium-robotics returns
        mujoco_utils.get_joint_qpos(model, data, joint)[0] = 99.0
        assert data.qpos[model.jnt_qposadr[joint_id]] == value
    free_qpos = np.array([1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0])
    mujoco_utils.set_joint_qpos(model, data, "free", free_qpos)
    np.testing.assert_array_equal(mujoco_utils.get_joint_qpos(model, data, "free"), free_qpos)
    mujoco_utils.set_joint_qpos(model, data, "ball", [0.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(mujoco_utils.get_joint_qpos(model, data, "ball"), [0.0, 1.0, 0.0, 0.0])
    with pytest.raises(AssertionError, match="not part of the model"):  # gymnasium-robotics' own message
        mujoco_utils.set_joint_qpos(model, data, "no_such_joint", 0.0)


def test_fix_is_a_no_op_without_gymnasium_robotics(monkeypatch):
    registry_before = dict(gym.registry)
    monkeypatch.setitem(sys.modules, "gymnasium_robotics", None)  # `import gymnasium_robotics` now fails
    monkeypatch.setitem(sys.modules, "gymnasium_robotics.utils", None)
    monkeypatch.setitem(sys.modules, "gymnasium_robotics.envs.fetch.reach", None)
    assert apply_mujoco_joint_type_fix() == ()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fetch.register_fetch_envs()
    assert dict(gym.registry) == registry_before
    with pytest.raises(ImportError, match=r"sb3_robust\[robotics\]"):
        make_fetch_reach()


@pytest.mark.parametrize(
    ("reward_type", "error"), [("bogus", ValueError), ("", ValueError), (1, TypeError), (None, TypeError)]
)
def test_invalid_reward_type(reward_type, error):
    with pytest.raises(error, match="reward_type"):
        make_fetch_reach(reward_type=reward_type)
    with pytest.raises(error, match="reward_type"):
        gym.make("FetchPush-v4", reward_type=reward_type)


# --- worker processes ---------------------------------------------------------------------------------------------


def _step_twice(vec_env):
    try:
        vec_env.seed(0)
        vec_env.reset()
        for _ in range(2):
            _, reward, _, infos = vec_env.step(np.zeros((2, 4), dtype=np.float32))
            assert reward.shape == (2,) and _sparse(reward)
            assert all("is_success" in info for info in infos)
        assert [spec.entry_point for spec in vec_env.get_attr("spec")] == [FETCH_ENTRY_POINTS["FetchReach-v4"]] * 2
    finally:
        vec_env.close()


def test_subproc_vec_env_children_step():
    """Under pytest the workers (forkserver, SB3's default) do not import sb3_robust: the "sb3_robust:" id makes them."""
    _step_twice(make_vec_env("sb3_robust:FetchReach-v4", n_envs=2, vec_env_cls=SubprocVecEnv))


def test_subproc_vec_env_plain_id_from_a_script(tmp_path):
    """
    From a script that imports sb3_robust, the plain id works in the workers: forkserver (here) and spawn workers
    re-import the parent's ``__main__`` before they build the env (spawn was checked by hand: it costs 5 s more).
    """
    script = tmp_path / "train_fetch.py"
    script.write_text(
        textwrap.dedent(
            """
            import sb3_robust  # registers the ids, in this process and in every worker (it re-imports this script)
            from stable_baselines3.common.env_util import make_vec_env
            from stable_baselines3.common.vec_env import SubprocVecEnv

            if __name__ == "__main__":
                env = make_vec_env("FetchReach-v4", n_envs=2, vec_env_cls=SubprocVecEnv)  # forkserver
                env.reset()
                _, reward, _, infos = env.step([env.action_space.sample() for _ in range(2)])
                assert set(reward.tolist()) <= {-1.0, 0.0} and all("is_success" in info for info in infos)
                assert env.get_attr("spec")[0].entry_point == "sb3_robust.envs.fetch:make_fetch_reach"
                env.close()
                print("STEPPED")
            """
        )
    )
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=TIMEOUT, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "STEPPED" in result.stdout, result.stdout
