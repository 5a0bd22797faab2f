// Login: a token from `prreach-gcs token create`, kept in this tab's session storage only.

import { h } from "../dom.js";

export function renderLogin(root, { onLogin }) {
  const input = h("input", {
    name: "token", type: "password", autocomplete: "off", required: true,
    "aria-label": "API token", placeholder: "token from prreach-gcs token create",
  });
  const message = h("p", { class: "error", role: "alert", "data-testid": "login-error" });
  const button = h("button", { type: "submit", "data-testid": "login-submit" }, "Log in");
  const form = h("form", { class: "login card", "data-testid": "login" },
    h("h1", {}, "Sign in"),
    h("p", { class: "muted" },
      "Paste an operator, regulator or admin token. It stays in this tab until you log out."),
    h("label", {}, "Token", input),
    button,
    message,
  );
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    message.textContent = "";
    button.disabled = true;
    try {
      await onLogin(input.value.trim());
    } catch (error) {
      message.textContent = error.status === 401
        ? `That token was not accepted: ${error.message}.`
        : `Could not sign in: ${error.message}`;
      input.select();
    } finally {
      button.disabled = false;
    }
  });
  root.replaceChildren(form);
  input.focus();
  return null;
}
