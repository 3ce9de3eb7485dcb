"""Tasks of one group (a campaign's cases of one random world) run in turn in one worker's case process, so
the world is drawn once; ungrouped tasks still spread over the workers (issue 27, the campaign's time)."""

from __future__ import annotations

import pytest

from mtlmilp.campaign import load_campaign
from mtlmilp.campaign.guard import Task
from mtlmilp.campaign.sweep import case_tasks


def test_the_cases_of_one_world_form_one_group_and_only_they():
    camp = load_campaign("rhc_random_worlds_100")
    tasks = case_tasks(camp, camp.cases())
    by_group: dict = {}
    for t, c in zip(tasks, camp.cases()):
        by_group.setdefault(t.group, []).append(c)
    assert len(by_group) == 100  # one per seed
    for members in by_group.values():
        assert len({c.seed for c in members}) == 1 and sorted(c.params["method"] for c in members) == [
            "bnb", "critical", "full"]


@pytest.mark.slow
def test_a_group_runs_in_one_case_process_and_other_tasks_spread(tmp_path):
    pytest.importorskip("distributed")
    from mtlmilp.campaign import DaskExecutor

    # os:getpid answers the pid of the case process that ran the task
    grouped = [Task(id=f"g{i}", target="os:getpid", wall_limit=60, group="world-7") for i in range(4)]
    alone = [Task(id=f"a{i}", target="time:sleep", args=(0.5,), wall_limit=60) for i in range(6)]
    with DaskExecutor("local", workers=2, dashboard=False) as ex:
        got = list(ex.run(grouped + alone))
    assert sorted(t.id for t, _ in got) == sorted(t.id for t in grouped + alone)  # each task once
    assert all(o.status == "ok" for _, o in got)
    order = [t.id for t, _ in got if t.group]
    assert order == ["g0", "g1", "g2", "g3"]  # in turn, in submission order
    assert len({o.value for t, o in got if t.group}) == 1  # one process for the group
    assert len({o.worker for t, o in got if not t.group}) == 2  # the others on both workers
