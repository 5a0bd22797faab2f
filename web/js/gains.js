// How a vehicle's state reads in a cell: link, armed, hazards, gain set, risk-to-go.

import { h } from "./dom.js";
import { duration, percentChange, probability } from "./format.js";
import { originLabel } from "./events.js";

export function linkBadge(live) {
  if (!live) return h("span", { class: "badge off" }, "no link");
  return live.connected
    ? h("span", { class: "badge ok" }, "connected")
    : h("span", { class: "badge warn" }, "lost");
}

export function armedBadge(live) {
  if (!live) return "–";
  return live.armed ? h("span", { class: "badge warn" }, "armed") : h("span", { class: "badge" }, "disarmed");
}

export function hazardBadges(live) {
  if (!live || !live.hazards.length) return h("span", { class: "muted" }, "none");
  return live.hazards.map((cause) => h("span", { class: "badge hazard" }, cause));
}

export function gainSetCell(gainSet) {
  if (!gainSet) return h("span", { class: "muted" }, "LQR (vehicle's own)");
  const verification = gainSet.verification || {};
  const verified = verification.verified; // an offline set's check; online sets fly only verified
  const solved = verification.solve_time_s;
  return h("span", {},
    `#${gainSet.id} ${originLabel(gainSet.origin)} (${gainSet.cause})`,
    " ",
    h("span", { class: `badge ${gainSet.status === "verified" ? "ok" : "warn"}` }, gainSet.status),
    verified === undefined ? null : h("span", { class: `badge ${verified ? "ok" : "warn"}` },
      verified ? "risk-bounded" : "not risk-bounded"),
    Number.isFinite(solved) ? h("span", { class: "muted small" }, ` solved in ${duration(solved)}`) : null,
  );
}

export function riskToGoCell(riskToGo) {
  if (!riskToGo || riskToGo.after === null) return h("span", { class: "muted" }, "–");
  return h("span", { title: `${riskToGo.cause}: with the gains flown before → with the new ones` },
    `${probability(riskToGo.before)} → ${probability(riskToGo.after)} `,
    h("span", { class: "muted" }, percentChange(riskToGo.before, riskToGo.after)));
}
