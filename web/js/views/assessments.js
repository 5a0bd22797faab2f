// Assessments: the list, and (operators) a .plan / WPL upload that is watched to completion.

import { get, post } from "../api.js";
import { fill, h } from "../dom.js";
import { localDateTime, probability } from "../format.js";
import { refresher } from "../refresh.js";

const POLL_MS = 1000;

export async function renderAssessments(root, { caller }) {
  const body = h("tbody");
  fill(root, h("section", { class: "card", "data-testid": "assessments" },
    h("h1", {}, "Assessments"),
    caller.role === "operator" ? uploadForm(() => poll.trigger()) : null,
    h("div", { class: "table-wrap" }, h("table", {},
      h("thead", {}, h("tr", {}, ...["#", "Submitted", "Status", "Verdict", "Risk", "Threshold",
        "Vehicle", "Operator"].map((name) => h("th", { scope: "col" }, name)))),
      body))));
  const refresh = async () => {
    const page = await get("assessments?limit=100");
    fill(body, page.items.map(row));
  };
  const poll = refresher(refresh, POLL_MS);
  await poll.trigger();
  return () => poll.stop();
}

function row(assessment) {
  return h("tr", { "data-testid": `assessment-${assessment.id}`, "data-status": assessment.status },
    h("td", {}, h("a", { href: `#/assessments/${assessment.id}` }, `#${assessment.id}`)),
    h("td", {}, localDateTime(assessment.created_at)),
    h("td", {}, h("span", { class: `badge status-${assessment.status}` }, assessment.status)),
    h("td", {}, verdictBadge(assessment.verdict)),
    h("td", { class: "num" }, probability(assessment.risk)),
    h("td", { class: "num" }, probability(assessment.threshold)),
    h("td", {}, assessment.vehicle_id === null ? "–"
      : h("a", { href: `#/vehicles/${assessment.vehicle_id}` }, `vehicle ${assessment.vehicle_id}`)),
    h("td", {}, assessment.operator || "–"),
  );
}

export function verdictBadge(verdict) {
  if (!verdict) return "–";
  return h("span", { class: `badge ${verdict === "accept" ? "ok" : "bad"}` }, verdict);
}

// A mission file is posted as it is: .plan as JSON, anything else as WPL text.
function uploadForm(submitted) {
  const file = h("input", { type: "file", name: "mission", accept: ".plan,.waypoints,.txt", required: true });
  const threshold = h("input", { type: "number", name: "threshold", min: "0", max: "1", step: "any",
                                 placeholder: "default", "aria-label": "threshold" });
  // What each cause does (docs/engine.md): the sourced city model, or the paper's.
  const hazardModel = h("select", { name: "hazard_model", "aria-label": "hazard model" },
    h("option", { value: "city" }, "city (sourced)"),
    h("option", { value: "uniform" }, "uniform (the paper's)"));
  const message = h("p", { class: "muted", role: "status", "data-testid": "submit-message" });
  const form = h("form", { class: "controls upload", "data-testid": "control-submit-assessment" },
    h("label", {}, "Mission (.plan or QGC WPL 110) ", file),
    h("label", {}, "Threshold (risk per flight) ", threshold),
    h("label", {}, "Hazard model ", hazardModel),
    h("button", { type: "submit" }, "Assess"),
    message);
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const chosen = file.files[0];
    if (!chosen) return;
    const text = await chosen.text();
    const type = chosen.name.endsWith(".plan") ? "application/json" : "text/plain";
    const options = new URLSearchParams({ hazard_model: hazardModel.value });
    if (threshold.value) options.set("threshold", threshold.value);
    const query = `?${options}`;
    message.className = "muted";
    message.textContent = `submitting ${chosen.name}…`;
    try {
      const accepted = await post(`assessments${query}`, text, type);
      fill(message, `${chosen.name}: assessment `,
        h("a", { href: `#/assessments/${accepted.id}` }, `#${accepted.id}`), ` ${accepted.status}`);
      submitted();
    } catch (error) {
      message.className = "error";
      message.textContent = `${chosen.name}: ${error.message}`;
    }
  });
  return form;
}
