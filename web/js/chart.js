// Risk-to-go over mission time (uPlot): the assessment's plan per cause with the nominal
// gains, and each gain change's before / after from the service's risk-to-go reports.

import { h } from "./dom.js";
import { duration, percentChange, probability } from "./format.js";
import { CAUSE_COLOURS } from "./map.js";

const HEIGHT = 240;

// Rest-of-mission risk at each leg start: 1 - prod over the remaining legs of (1 - r).
export function plannedRiskToGo(result, cause) {
  const outcome = result.assumptions?.primary_outcome || "person";
  const legs = result.legs || [];
  const times = legs.map((leg) => leg.start_time_s);
  if (legs.length) times.push(legs.at(-1).start_time_s + legs.at(-1).duration_s);
  const values = new Array(times.length).fill(0);
  let survive = 1;
  for (let i = legs.length - 1; i >= 0; i -= 1) {
    const risk = legs[i].risk?.nominal?.[cause]?.[outcome] ?? 0;
    survive *= 1 - risk;
    values[i] = 1 - survive;
  }
  return { times, values };
}

export class RiskChart {
  constructor(element) {
    this.element = element;
    this.plotHolder = h("div", { class: "chart-plot" });
    this.changes = h("ol", { class: "gain-changes", "data-testid": "gain-changes" });
    element.replaceChildren(this.plotHolder, this.changes);
    this.result = null;
    this.reports = [];
    this.plot = null;
    this.resize = new ResizeObserver(() => this.plot?.setSize(this.size()));
    this.resize.observe(element);
  }

  size() {
    return { width: Math.max(260, this.element.clientWidth - 8), height: HEIGHT };
  }

  setAssessment(result) {
    this.result = result;
    this.draw();
  }

  // A risk_to_go event: the rest of the flight's risk with the gains before and after.
  addReport(event) {
    if (this.reports.some((r) => r.id === event.id)) return;
    this.reports.push(event);
    this.reports.sort((a, b) => a.details.mission_time_s - b.details.mission_time_s);
    this.draw();
  }

  draw() {
    if (this.removed) return;
    const causes = Object.keys(CAUSE_COLOURS);
    const planned = causes.map((c) => (this.result
      ? plannedRiskToGo(this.result, c) : { times: [], values: [] }));
    const xs = [...new Set([
      ...(planned[0]?.times || []),
      ...this.reports.map((r) => r.details.mission_time_s),
    ])].sort((a, b) => a - b);
    const at = (times, values) => xs.map((x) => {
      const i = times.indexOf(x);
      return i < 0 ? null : values[i];
    });
    const reportSeries = (key) => at(
      this.reports.map((r) => r.details.mission_time_s),
      this.reports.map((r) => r.details[key]),
    );
    const data = [
      xs,
      ...planned.map((p) => at(p.times, p.values)),
      reportSeries("before"),
      reportSeries("after"),
    ];
    const series = [
      { label: "mission time", value: (u, v) => (v === null ? "–" : `${v.toFixed(1)} s`) },
      ...causes.map((cause) => ({
        label: `${cause} (assessed)`, stroke: CAUSE_COLOURS[cause], width: 1.5, spanGaps: true,
        points: { show: false }, value: (u, v) => probability(v),
      })),
      { label: "before gain change", stroke: "#000000", width: 0, paths: () => null,
        points: { show: true, size: 9, stroke: "#000000", fill: "#ffffff", width: 2 },
        value: (u, v) => probability(v) },
      { label: "after gain change", stroke: "#000000", width: 0, paths: () => null,
        points: { show: true, size: 9, stroke: "#000000", fill: "#000000" },
        value: (u, v) => probability(v) },
    ];
    const options = {
      ...this.size(),
      series,
      scales: { x: { time: false } },
      axes: [
        { label: "mission time (s)" },
        { label: "risk-to-go (per flight)", size: 70, values: (u, ticks) => ticks.map(probability) },
      ],
      legend: { live: false },
    };
    this.plot?.destroy();
    this.plot = new uPlot(options, data, this.plotHolder);
    this.element.dataset.reports = String(this.reports.length);
    this.element.replaceChildren(this.plotHolder, this.changes);
    this.changes.replaceChildren(...this.reports.map(({ details: d }) => h("li", {},
      `t = ${duration(d.mission_time_s)} into the mission (${d.cause}): `,
      `${probability(d.before)} → ${probability(d.after)} `,
      h("span", { class: "muted" }, percentChange(d.before, d.after)),
    )));
  }

  remove() {
    this.removed = true;
    this.resize.disconnect();
    this.plot?.destroy();
  }
}
