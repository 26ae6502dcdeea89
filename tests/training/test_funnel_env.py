"""The analytic funnel: spaces, seeding, penetration geometry, rewards and episode ends."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gymnasium_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from training.funnel_env import (
    ENV_ID,
    PENALTY_TASK,
    WIDE_FUNNEL,
    BatchedFunnelVecEnv,
    FunnelGeometry,
    FunnelSphereEnv,
    FunnelTask,
    funnel_penetration,
    geometry_rows,
    sample_starts,
    straight_path_blocked,
)

R = FunnelTask().sphere_radius
Z = np.array([0.0, 0.0, 1.0])
# The wide funnel's wall in the x-z meridian plane (axis z): (s, rho) from (0, Rt) to (L, Rm).
WALL_TANGENT = np.array([WIDE_FUNNEL.mouth_radius - WIDE_FUNNEL.throat_radius, WIDE_FUNNEL.length])
WALL_TANGENT /= np.linalg.norm(WALL_TANGENT)  # (x, z) components
OUTWARD = np.array([WALL_TANGENT[1], 0.0, -WALL_TANGENT[0]])  # away from the axis
WALL_MIDPOINT = np.array(
    [(WIDE_FUNNEL.throat_radius + WIDE_FUNNEL.mouth_radius) / 2, 0.0, WIDE_FUNNEL.length / 2]
)


def penetration(position, axis=Z, geometry=WIDE_FUNNEL):
    depth, normal = funnel_penetration(
        np.atleast_2d(position),
        np.atleast_2d(axis),
        geometry.throat_radius,
        geometry.mouth_radius,
        geometry.length,
        R,
    )
    return depth[0], normal[0]


def random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_registered_id_makes_the_env():
    dut = gym.make(ENV_ID)
    assert isinstance(dut.unwrapped, FunnelSphereEnv)
    dut.close()


def test_gymnasium_env_checker_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gymnasium_check_env(FunnelSphereEnv(), skip_render_check=True)


def test_sb3_check_env_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(FunnelSphereEnv(), warn=True)


def test_same_seed_gives_the_same_episode():
    actions = np.random.default_rng(0).uniform(-1, 1, (30, 3)).astype(np.float32)

    def episode(seed):
        dut = FunnelSphereEnv()
        observations, rewards = [dut.reset(seed=seed)[0]], []
        for action in actions:
            observation, reward, terminated, truncated, _ = dut.step(action)
            observations.append(observation)
            rewards.append(reward)
            if terminated or truncated:
                break
        return np.array(observations), np.array(rewards)

    first, second, other = episode(11), episode(11), episode(12)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])
    assert not np.array_equal(first[0][0], other[0][0])


def test_batched_env_has_the_single_env_dynamics():
    """One batched env and the single env, seeded alike, give the same episode."""
    single = FunnelSphereEnv()
    dut = BatchedFunnelVecEnv(1, seed=4)
    np.testing.assert_array_equal(dut.reset()[0], single.reset(seed=4)[0])
    for action in np.random.default_rng(1).uniform(-1, 1, (20, 3)).astype(np.float32):
        observation, reward, terminated, truncated, _ = single.step(action)
        batched_observation, batched_reward, done, infos = dut.step(action[None])
        assert batched_reward[0] == pytest.approx(reward, rel=1e-6)
        assert done[0] == (terminated or truncated)
        if done[0]:
            np.testing.assert_array_equal(infos[0]["terminal_observation"], observation)
            break
        np.testing.assert_array_equal(batched_observation[0], observation)


def test_batched_env_resets_finished_episodes():
    dut = BatchedFunnelVecEnv(64, seed=0)
    observations = dut.reset()
    for _ in range(20):
        # Straight at the target: some arrive, some tear the wall.
        observations, _, dones, infos = dut.step(observations[:, :3] * 5)
        for done, info in zip(dones, infos, strict=True):
            assert done == ("terminal_observation" in info)
    assert np.all(np.linalg.norm(observations[:, :3], axis=1) > FunnelTask().success_distance)


def test_starts_are_in_the_box_and_never_deep_in_the_wall():
    rng = np.random.default_rng(3)
    geometry = geometry_rows(WIDE_FUNNEL, 2000)
    positions, axes = sample_starts(rng, 2000, geometry, FunnelTask())
    assert np.all(np.abs(positions) <= 0.5)
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0)
    depth, _ = funnel_penetration(positions, axes, *geometry.T, R)
    assert np.all(depth <= 0.5 * R)
    # Enough starts lie behind the wall for the funnel to teach sliding along it.
    assert straight_path_blocked(positions, axes, geometry, FunnelTask()).mean() > 0.15


def test_sphere_touching_the_wall_has_no_depth():
    depth, normal = penetration(WALL_MIDPOINT + OUTWARD * R * (1 + 1e-9))
    assert depth == 0.0
    np.testing.assert_array_equal(normal, 0.0)
    assert penetration(WALL_MIDPOINT + OUTWARD * R * (1 - 1e-6))[0] > 0.0


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_depth_and_direction_inside_the_wall(side):
    depth_expected = 0.07
    rng = np.random.default_rng(5)
    rotation = random_rotation(rng)
    position = WALL_MIDPOINT + side * OUTWARD * (R - depth_expected)
    depth, normal = penetration(rotation @ position, rotation @ Z)
    assert depth == pytest.approx(depth_expected)
    np.testing.assert_allclose(normal, rotation @ (side * OUTWARD), atol=1e-12)


def test_depth_at_the_throat_pushes_towards_the_axis():
    depth_expected = 0.03
    radial = np.array([np.cos(0.7), np.sin(0.7), 0.0])
    position = (WIDE_FUNNEL.throat_radius - R + depth_expected) * radial
    depth, normal = penetration(position)
    assert depth == pytest.approx(depth_expected)
    np.testing.assert_allclose(normal, -radial, atol=1e-12)
    # The target itself, at the throat's centre, is free.
    assert penetration(np.zeros(3))[0] == 0.0


def test_geometry_rejects_nonpositive_dimensions():
    with pytest.raises(ValueError, match="positive"):
        FunnelGeometry(throat_radius=0.0)


def test_task_rejects_a_step_that_jumps_the_wall():
    with pytest.raises(ValueError, match="step length"):
        FunnelTask(action_bound=3.0)


def test_reaching_the_target_terminates_with_the_bonus():
    dut = FunnelSphereEnv()
    dut.reset(seed=0, options={"position": [0.0, 0.0, 0.15], "axis": Z})
    observation, reward, terminated, truncated, info = dut.step(np.array([0.0, 0.0, -1.0]))
    assert terminated and not truncated and info["reached"]
    np.testing.assert_allclose(observation[:3], [0.0, 0.0, -0.05], atol=1e-7)
    assert reward == pytest.approx(-0.05 + 5.0)


def push_into_wall(task):
    """One step of 0.1 m into the wall from 0.05 m deep: ends 0.15 m = 0.75 r deep."""
    dut = FunnelSphereEnv(task=task)
    start = WALL_MIDPOINT + OUTWARD * (R - 0.05)
    dut.reset(seed=0, options={"position": start, "axis": Z})
    result = dut.step(-OUTWARD.astype(np.float32))
    return (start - 0.1 * OUTWARD), result


def test_deep_penetration_terminates_with_the_penalty():
    end, (observation, reward, terminated, truncated, info) = push_into_wall(FunnelTask())
    assert terminated and not truncated and info["deep_penetration"]
    np.testing.assert_allclose(observation[3:], 0.75 * OUTWARD, atol=1e-6)
    assert reward == pytest.approx(-np.linalg.norm(end) - 10.0)


def test_penalty_task_charges_force_and_keeps_going():
    end, (observation, reward, terminated, truncated, info) = push_into_wall(PENALTY_TASK)
    assert not terminated and not truncated and info["deep_penetration"]
    expected = -np.linalg.norm(end) - PENALTY_TASK.force_penalty_weight * 0.75**2
    assert reward == pytest.approx(expected)


def test_episode_is_truncated_after_the_step_limit():
    dut = FunnelSphereEnv()
    dut.reset(seed=0, options={"position": [0.0, 0.0, -0.4], "axis": Z})
    for step in range(1, FunnelTask().max_episode_steps + 1):
        _, reward, terminated, truncated, _ = dut.step(np.zeros(3, dtype=np.float32))
        assert not terminated
        assert truncated == (step == FunnelTask().max_episode_steps)
    assert reward == pytest.approx(-0.4)


def test_velocity_norm_is_clipped_to_the_bound():
    dut = FunnelSphereEnv()
    dut.reset(seed=0, options={"position": [0.0, 0.0, -0.4], "axis": Z})
    observation, *_ = dut.step(np.array([1.0, 1.0, 0.0], dtype=np.float32))
    step = -observation[:3] - np.array([0.0, 0.0, -0.4])
    assert np.linalg.norm(step) == pytest.approx(0.1, rel=1e-6)


def test_bad_reset_options_are_rejected():
    dut = FunnelSphereEnv()
    with pytest.raises(ValueError, match="position"):
        dut.reset(options={"position": [1.0, 2.0]})
    with pytest.raises(ValueError, match="unknown reset options"):
        dut.reset(options={"speed": 1.0})
