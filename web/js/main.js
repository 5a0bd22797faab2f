// The dashboard shell: login state, the header, and a hash router over the views.

import { get, session } from "./api.js";
import { h } from "./dom.js";
import { live } from "./live.js";
import { renderAssessments } from "./views/assessments.js";
import { renderFleet } from "./views/fleet.js";
import { renderLogin } from "./views/login.js";
import { renderReport } from "./views/report.js";
import { renderVehicle } from "./views/vehicle.js";

const ROUTES = [
  [/^#\/fleet$/, renderFleet],
  [/^#\/vehicles\/(\d+)$/, renderVehicle],
  [/^#\/assessments$/, renderAssessments],
  [/^#\/assessments\/(\d+)$/, renderReport],
];

const view = document.getElementById("view");
const header = {
  nav: document.querySelector(".nav"),
  live: document.querySelector("[data-testid=live-state]"),
  whoami: document.querySelector("[data-testid=whoami]"),
  logout: document.querySelector("[data-testid=logout]"),
};
const LIVE_LABELS = { connecting: "connecting…", live: "live", retrying: "reconnecting…" };

let caller = null; // GET /me: { name, role, operator }
let cleanup = null;

async function route() {
  cleanup?.();
  cleanup = null;
  if (!session.token || !caller) {
    if (session.token && (await identify())) return route();
    showShell(false);
    cleanup = renderLogin(view, { onLogin: login });
    return;
  }
  showShell(true);
  const hash = location.hash || "#/fleet";
  for (const [pattern, render] of ROUTES) {
    const match = hash.match(pattern);
    if (match) {
      cleanup = await render(view, { caller, live, params: match.slice(1).map(Number) });
      return;
    }
  }
  location.hash = "#/fleet";
}

// Who the stored token belongs to; false (and the token dropped) when it is refused.
async function identify() {
  try {
    caller = await get("me");
    await live.start();
    return true;
  } catch (error) {
    session.token = null;
    caller = null;
    throw error;
  }
}

async function login(token) {
  session.token = token;
  await identify(); // throws (to the login form) when the token is refused
  if (!location.hash || location.hash === "#/login") location.hash = "#/fleet";
  else await route();
}

function logout() {
  session.token = null;
  caller = null;
  live.stop();
  location.hash = "#/login";
  route();
}

function showShell(signedIn) {
  for (const element of [header.nav, header.live, header.whoami, header.logout]) {
    element.hidden = !signedIn;
  }
  header.whoami.replaceChildren();
  if (signedIn) {
    header.whoami.append(
      h("span", { class: `role role-${caller.role}` }, caller.role),
      ` ${caller.name}${caller.operator ? ` · ${caller.operator}` : ""}`,
    );
  }
}

live.addEventListener("state", (event) => {
  header.live.textContent = LIVE_LABELS[event.detail] || "";
  header.live.dataset.state = event.detail;
});
header.logout.addEventListener("click", logout);
window.addEventListener("prreach:unauthorised", () => caller && logout());
window.addEventListener("hashchange", route);
route().catch(() => route());
