// Fleet: every vehicle the caller may see, one row each, kept live.

import { get } from "../api.js";
import { fill, h } from "../dom.js";
import { eventSummary } from "../events.js";
import { armedBadge, gainSetCell, hazardBadges, linkBadge, riskToGoCell } from "../gains.js";
import { localTime } from "../format.js";
import { refresher } from "../refresh.js";

const POLL_MS = 1000; // link, mode and armed are live state, not events

export async function renderFleet(root, { live }) {
  const body = h("tbody");
  const empty = h("p", { class: "muted", hidden: true }, "No vehicles yet: start `prreach-gcs serve` with a link.");
  fill(root, h("section", { class: "card", "data-testid": "fleet" },
    h("h1", {}, "Fleet"),
    h("div", { class: "table-wrap" },
      h("table", { class: "fleet" },
        h("thead", {}, h("tr", {},
          ...["Vehicle", "Link", "Mode", "Armed", "Hazards", "Active gain set", "Risk-to-go",
              "Last event"].map((name) => h("th", { scope: "col" }, name)))),
        body)),
    empty));
  const lastEvents = new Map();
  let vehicles = [];

  const draw = () => {
    fill(body, vehicles.map((vehicle) => row(vehicle, lastEvents.get(vehicle.id))));
    empty.hidden = vehicles.length > 0;
  };
  const refresh = async () => {
    vehicles = (await get("vehicles?limit=500")).items;
    await Promise.all(vehicles.filter((v) => !lastEvents.has(v.id)).map(async (v) => {
      const page = await get(`vehicles/${v.id}/events?limit=1`);
      lastEvents.set(v.id, page.items[0] ?? null); // later ones arrive on the live feed
    }));
    draw();
  };
  await refresh();
  const poll = refresher(refresh, POLL_MS);
  const unsubscribe = live.subscribe((event) => {
    if (event.vehicle_id === null) return;
    const known = lastEvents.get(event.vehicle_id);
    if (!known || known.id < event.id) lastEvents.set(event.vehicle_id, event);
    draw();
    poll.trigger();
  });
  return () => {
    poll.stop();
    unsubscribe();
  };
}

function row(vehicle, lastEvent) {
  const live = vehicle.live;
  return h("tr", { "data-testid": `vehicle-${vehicle.id}` },
    h("td", {}, h("a", { href: `#/vehicles/${vehicle.id}` }, vehicle.name || `vehicle ${vehicle.id}`),
      h("div", { class: "muted small" }, `sysid ${vehicle.system_id}${vehicle.operator ? ` · ${vehicle.operator}` : ""}`)),
    h("td", { "data-col": "link" }, linkBadge(live)),
    h("td", { "data-col": "mode" }, live?.mode || "–"),
    h("td", { "data-col": "armed" }, armedBadge(live)),
    h("td", { "data-col": "hazards" }, hazardBadges(live)),
    h("td", { "data-col": "gain-set" }, gainSetCell(vehicle.active_gain_set)),
    h("td", { "data-col": "risk-to-go" }, riskToGoCell(vehicle.risk_to_go)),
    h("td", { "data-col": "last-event" }, lastEvent
      ? [h("time", { datetime: lastEvent.wall_time }, localTime(lastEvent.wall_time)), " ", eventSummary(lastEvent)]
      : h("span", { class: "muted" }, "–")),
  );
}
