from offboard.scenario import load_scenario


def test_paper_scenario_loads_with_the_papers_gains() -> None:
    sc = load_scenario()
    assert sc.target.position_m == (5.0, 5.0, 10.0)
    assert sc.controller.gains.z.c == 3.0 and sc.controller.gains.x.c == 1.0
