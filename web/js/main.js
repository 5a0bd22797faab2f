// The dashboard shell: login state, the header, and a hash router over the views.

import { ApiError, get, session } from "./api.js";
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
let shown = null; // the view on screen: { container, cleanup }

// Each view renders into a container of its own, so a view still loading when the user moves
// on writes only into its detached container, and is cleaned up as soon as it has loaded.
async function route() {
  const previous = shown;
  const current = { container: h("div", { class: "view" }), cleanup: null };
  shown = current;
  previous?.cleanup?.();
  view.replaceChildren(current.container);
  let cleanup = null;
  try {
    cleanup = await renderRoute(current.container);
  } catch (error) {
    if (error instanceof ApiError && error.status === 401) return logout();
    current.container.replaceChildren(h("p", { class: "error card" }, error.message));
  }
  if (shown === current) current.cleanup = cleanup;
  else cleanup?.();
}

async function renderRoute(container) {
  if (!session.token || !caller) {
    if (session.token && (await identify())) return renderRoute(container);
    showShell(false);
    return renderLogin(container, { onLogin: login });
  }
  showShell(true);
  const hash = location.hash || "#/fleet";
  for (const [pattern, render] of ROUTES) {
    const match = hash.match(pattern);
    if (match) return render(container, { caller, live, params: match.slice(1).map(Number) });
  }
  location.hash = "#/fleet";
  return null;
}

// Who the stored token belongs to; throws (and drops the token) when it is refused.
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
  if (location.hash === "#/login") route();
  else location.hash = "#/login";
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
route();
