"""Closed-form checks of the update rules, eq. (11), (12) and the others."""

import numpy as np
import pytest

from marl_highway.learners import LEARNERS, Epsilon, make

S, S2 = np.array([1, 2, 3, 4, 0, 0, 0, 0]), np.array([1, 2, 3, 5, 0, 0, 0, 0])


def learner(name, **kw):
    return make(name, 6, alpha=0.9, discount=0.2, epsilon=0.0, seed=0, **kw)


def test_q_learning_first_crash_update_is_minus_90():
    q = learner("qlearning")
    q.learn(S, 3, -100.0, S2, None, True)
    assert q.q(S)[3] == pytest.approx(-90.0)  # 0 + 0.9 (-100 + 0 - 0)
    assert q.q(S).tolist().count(0.0) == 5


def test_eq11_bootstraps_from_the_max_eq12_from_the_next_action():
    q, s = learner("qlearning"), learner("sarsa")
    for agent in (q, s):
        agent.table[S2.tobytes()] = [-5.0, -1.0, -9.0, -2.0, -3.0, -4.0]
        agent.table[S.tobytes()] = [0.0, -10.0, 0.0, 0.0, 0.0, 0.0]
        agent.learn(S, 1, -2.0, S2, 2, False)
    assert q.q(S)[1] == pytest.approx(-10 + 0.9 * (-2 + 0.2 * -1.0 + 10))  # eq. (11): max = -1
    assert s.q(S)[1] == pytest.approx(-10 + 0.9 * (-2 + 0.2 * -9.0 + 10))  # eq. (12): Q(s', a'=2) = -9


def test_expected_sarsa_bootstraps_from_the_policy_expectation():
    e = make("expected_sarsa", 6, alpha=0.5, discount=0.5, epsilon=0.3, seed=0)
    e.table[S2.tobytes()] = [-6.0, 0.0, -6.0, -6.0, -6.0, -6.0]
    e.learn(S, 0, 1.0, S2, None, False)
    expected = 0.3 * (-30.0 / 6) + 0.7 * 0.0
    assert e.q(S)[0] == pytest.approx(0.5 * (1.0 + 0.5 * expected))


def test_double_q_updates_one_table_from_the_other():
    d = learner("double_q")
    d.learn(S, 0, -100.0, S2, None, True)
    a, b = (t.get(S.tobytes(), [0.0] * 6)[0] for t in (d.table, d.table_b))
    assert sorted([a, b]) == [pytest.approx(-90.0), 0.0]
    assert d.q(S)[0] == pytest.approx(-90.0)  # acting uses QA + QB


def test_dyna_q_plans_from_its_model():
    d = learner("dyna_q", planning_steps=3)
    d.learn(S, 2, -100.0, S2, None, True)
    # one real update and three planning replays of the only remembered pair, each eq. (11)
    expected = 0.0
    for _ in range(4):
        expected += 0.9 * (-100.0 - expected)
    assert d.q(S)[2] == pytest.approx(expected)


def test_sarsa_without_next_action_is_an_error():
    with pytest.raises(ValueError, match="next_action"):
        learner("sarsa").learn(S, 0, -1.0, S2, None, False)


def test_epsilon_schedules():
    e = Epsilon(0.1, 0.99, "episode")
    assert e(0, 500) == 0.1 and e(3, 0) == pytest.approx(0.1 * 0.99**3)
    assert Epsilon(0.1, 0.9)(7, 2) == pytest.approx(0.1 * 0.81)  # the default reading: t counts steps
    assert Epsilon.parse("0.1*0.9^t") == Epsilon(0.1, 0.9) and Epsilon.parse(0.1) == Epsilon(0.1, 1.0)
    with pytest.raises(ValueError, match="epsilon decay = 1.5"):
        Epsilon(0.1, 1.5)
    with pytest.raises(ValueError, match="expected a number or START\\*DECAY\\^t"):
        Epsilon.parse("fast")
    agent = learner("qlearning")
    agent.schedule = Epsilon(0.1, 0.5, "episode")
    agent.end_episode()
    assert agent.epsilon == pytest.approx(0.05)


def test_greedy_ties_are_broken_at_random_and_seeded():
    picks = [make("qlearning", 6, epsilon=0.0, seed=k).act(S) for k in range(60)]
    assert set(picks) == set(range(6))
    a, b = (make("sarsa", 6, epsilon=0.5, seed=7) for _ in range(2))
    assert [a.act(S) for _ in range(200)] == [b.act(S) for _ in range(200)]


def test_greedy_action_and_exploration_rate():
    agent = make("qlearning", 6, epsilon=0.2, seed=1)
    agent.table[S.tobytes()] = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    acts = np.array([agent.act(S) for _ in range(20_000)])
    # greedy with 1 - eps, plus eps / 6 from exploration
    assert np.mean(acts == 4) == pytest.approx(0.8 + 0.2 / 6, abs=0.01)


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_save_load_round_trip(name, tmp_path):
    agent = learner(name)
    rng = np.random.default_rng(0)
    for _ in range(50):
        s, s2 = rng.integers(0, 4, 8), rng.integers(0, 4, 8)
        agent.learn(s, int(rng.integers(6)), float(rng.normal()), s2, int(rng.integers(6)), bool(rng.random() < 0.2))
    agent.end_episode()
    path = tmp_path / "table.npz"
    agent.save(path)
    again = learner(name)
    again.load(path)
    assert again.table == agent.table and again.episode == 1 and again.steps == 50
    if name == "double_q":
        assert again.table_b == agent.table_b
    if name == "dyna_q":
        assert again.model == agent.model
    # The exploration stream resumes where it was: a loaded learner acts as the original would.
    state = rng.integers(0, 4, 8)
    assert [again.act(state) for _ in range(300)] == [agent.act(state) for _ in range(300)]


def test_corrupt_or_mismatched_table_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a table")
    with pytest.raises(ValueError, match="not a learner table saved by marl-highway"):
        learner("sarsa").load(bad)
    good = tmp_path / "q.npz"
    learner("qlearning").save(good)
    with pytest.raises(ValueError, match="holds a qlearning table with 6 actions; this learner is sarsa"):
        learner("sarsa").load(good)
    wide = learner("qlearning")
    wide.state_size = 9
    with pytest.raises(ValueError, match="table states have 8 features; this learner's observations have 9"):
        agent = learner("qlearning")
        agent.learn(np.zeros(8, dtype=np.int64), 0, 1.0, np.zeros(8, dtype=np.int64), None, True)
        agent.save(good)
        wide.load(good)
    with pytest.raises(ValueError, match="algorithm = 'ppo'"):
        make("ppo", 6)
    with pytest.raises(ValueError, match="alpha = 1.5"):
        make("sarsa", 6, alpha=1.5)


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_q_init_is_where_every_row_starts(name):
    agent = learner(name, q_init=-100.0)
    assert agent.q(S).tolist() == [-100.0 * (2 if name == "double_q" else 1)] * 6  # Double Q acts on QA + QB
    agent.learn(S, 3, -100.0, S2, 0, True)
    if name in ("qlearning", "sarsa", "expected_sarsa"):  # one update from -100 towards -100 leaves it there
        assert agent.q(S)[3] == pytest.approx(-100.0)
    with pytest.raises(ValueError, match="q_init = nan: expected a finite number"):
        learner(name, q_init=float("nan"))


def test_q_init_mismatch_on_load_is_refused(tmp_path):
    agent = learner("sarsa", q_init=-5.0)
    agent.learn(S, 1, -1.0, S2, 2, False)
    agent.save(tmp_path / "t.npz")
    with pytest.raises(ValueError, match="q_init = -5.0; this learner has q_init = 0.0"):
        learner("sarsa").load(tmp_path / "t.npz")
    again = learner("sarsa", q_init=-5.0)
    again.load(tmp_path / "t.npz")
    assert again.q(S).tolist() == agent.q(S).tolist()


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_greedy_acting_touches_neither_table_nor_stream(name):
    agent = make(name, 6, epsilon=1.0, seed=0)  # training would always explore
    agent.table[S.tobytes()] = [0.0, -1.0, 5.0, 5.0, -2.0, 0.0]
    if name == "double_q":
        agent.table_b[S.tobytes()] = [0.0] * 6
    twin = make(name, 6, epsilon=1.0, seed=0)
    before = dict(agent.table)
    assert agent.act(S, greedy=True) == 2  # the first best action
    assert agent.act(S2, greedy=True) == 0  # an unseen state: all tie at q_init
    assert agent.table == before and S2.tobytes() not in agent.table
    assert [agent.act(S) for _ in range(20)] == [twin.act(S) for _ in range(20)]  # the stream is untouched


def _saved(tmp_path, algorithm="dyna_q"):
    learner = make(algorithm, 6, seed=0)
    for k in range(5):
        learner.learn(np.full(8, k, np.int64), k % 6, -1.0, np.full(8, k + 1, np.int64), 2, False)
    path = tmp_path / "t.npz"
    learner.save(path)
    return learner, path


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})


@pytest.mark.parametrize("damage", ["empty", "truncated", "no-meta", "meta-list", "states-1d", "nan-q",
                                    "negative-episode", "bad-model"])
def test_a_damaged_table_is_one_clear_error_and_changes_nothing(tmp_path, damage):
    import json

    learner, path = _saved(tmp_path)
    raw = path.read_bytes()
    meta = json.loads(str(np.load(path)["meta"]))
    if damage == "empty":
        path.write_bytes(b"")
    elif damage == "truncated":
        path.write_bytes(raw[: len(raw) // 2])
    elif damage == "no-meta":
        _rewrite(path, meta=None)
    elif damage == "meta-list":
        _rewrite(path, meta=np.array(json.dumps([1, 2])))
    elif damage == "states-1d":
        _rewrite(path, states=np.arange(5))
    elif damage == "nan-q":
        q = np.load(path)["q"].copy()
        q[0, 0] = np.nan
        _rewrite(path, q=q)
    elif damage == "negative-episode":
        _rewrite(path, meta=np.array(json.dumps({**meta, "episode": -3})))
    else:
        _rewrite(path, model_action=np.zeros(1, np.int64))
    fresh = make("dyna_q", 6, seed=0)
    before = (dict(fresh.table), fresh.episode, fresh.rng.bit_generator.state)
    with pytest.raises(ValueError, match=str(path)):
        fresh.load(path)
    assert (dict(fresh.table), fresh.episode, fresh.rng.bit_generator.state) == before


def test_loading_reads_only_known_arrays_and_refuses_oversized_ones(tmp_path, monkeypatch):
    learner, path = _saved(tmp_path, "sarsa")
    _rewrite(path, junk=np.zeros(1000))
    fresh = make("sarsa", 6, seed=0)
    fresh.load(path)  # an unknown array is not read
    assert fresh.table == learner.table
    monkeypatch.setattr(type(fresh), "MAX_ARRAY_BYTES", 4000)
    with pytest.raises(ValueError, match="array 'junk' takes 8,128 bytes, more than 4,000"):
        make("sarsa", 6, seed=0).load(path)


@pytest.mark.parametrize("bad, message", [({"action": -1}, r"action = -1: allowed values are integers 0 \.\. 5"),
                                          ({"action": True}, "action = True"),
                                          ({"next_action": 6}, "next_action = 6"),
                                          ({"reward": float("nan")}, "reward = nan: must be a finite number")])
def test_learn_refuses_what_would_update_the_wrong_value(bad, message):
    ln = learner("sarsa")
    args = {"obs": S, "action": 1, "reward": -1.0, "next_obs": S2, "next_action": 2, "terminated": False, **bad}
    with pytest.raises(ValueError, match=message):
        ln.learn(**args)
    assert ln.table == {} and ln.steps == 0
