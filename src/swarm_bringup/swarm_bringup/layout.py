"""The Foxglove layout of a run: the 3-D scene, link margins, K_i(t) and the nodes' messages.

It reads topics that are both recorded in ``run.mcap`` and served live by ``live_view``, with
their ROS 2 names, so the same layout works on a bag and on a live run; one panel, V_p against
its bound, reads ``/live/energy``, which only the live view computes (on a bag: ``energy.pdf``).
``experiment`` writes it next to the bag (``foxglove_layout.json``, for the run's scenario);
``config/foxglove/default_layout.json`` is the one of the default scenario.
"""

from __future__ import annotations

from swarm_teleop_core import topics
from swarm_teleop_core.scenario import Scenario

ENERGY_TOPIC = 'live/energy'  # JSON, computed by live_view (relative, like every topic)


def layout_json(scenario: Scenario, namespace: str = topics.ROOT) -> str:
    """The layout as Foxglove's JSON (built with the Foxglove SDK's layout types), for the
    topics of a swarm in ``namespace``."""
    import foxglove.layouts as fl

    def name(topic: str) -> str:
        return topics.resolve(namespace, topic)
    edges = scenario.tree.edges
    margins = [fl.PlotSeries(value=f'{name(topics.WORLD_LINKS)}.margin[{k}]',
                             label=f'r - |x_{i + 1} - x_{j + 1}|')
               for k, (i, j) in enumerate(edges)]
    gains = [fl.PlotSeries(value=f'{name(topics.controller_state(i + 1))}.gain',
                           label=f'K_{i + 1}')
             for i in range(scenario.n_slaves)]
    plots = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=fl.PlotPanel(
            title='Link margins [m] (0: a link at r)',
            config=fl.PlotConfig(paths=margins, min_y_value=0.0, show_legend=True))),
        fl.SplitItem(content=fl.PlotPanel(
            title='Coupling gains K_i(t), eq. (22)',
            config=fl.PlotConfig(paths=gains, show_legend=True))),
        fl.SplitItem(content=fl.PlotPanel(
            title='V_p(t) of (3) against V_p(0) + Delta (Theorem 1; live only)',
            config=fl.PlotConfig(paths=[
                fl.PlotSeries(value=f'{name(ENERGY_TOPIC)}.V_p', label='V_p'),
                fl.PlotSeries(value=f'{name(ENERGY_TOPIC)}.V_p_bound', label='V_p(0) + Delta')],
                min_y_value=0.0, show_legend=True))),
        fl.SplitItem(content=fl.LogPanel(title='Node messages (/rosout)'))])
    scene = fl.ThreeDeePanel(title=f'{scenario.name}: slaves, radius r, links by margin, '
                                   'operator force',
                             config=fl.ThreeDeeConfig(
                                 follow_tf=topics.WORLD_FRAME,
                                 topics={name(topics.WORLD_MARKERS):
                                         fl.BaseRendererRosMarkerTopicSettings(visible=True)}))
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=3, content=scene),
        fl.SplitItem(proportion=2, content=plots)])).to_json()
