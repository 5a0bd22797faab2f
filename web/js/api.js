// The dashboard's only door to the service: /api/v1 with the tab's bearer token.

export const API = "/api/v1";
const TOKEN_KEY = "prreach-gcs.token";

export const session = {
  get token() {
    return sessionStorage.getItem(TOKEN_KEY);
  },
  set token(value) {
    if (value) sessionStorage.setItem(TOKEN_KEY, value);
    else sessionStorage.removeItem(TOKEN_KEY);
  },
};

// A refused request, with the problem+json detail the API sends (RFC 9457).
export class ApiError extends Error {
  constructor(status, title, detail) {
    super(detail || title || `HTTP ${status}`);
    this.status = status;
    this.title = title;
  }
}

export function authHeaders(extra = {}) {
  const token = session.token;
  return token ? { ...extra, Authorization: `Bearer ${token}` } : extra;
}

export async function request(path, { method = "GET", body, contentType, signal } = {}) {
  const headers = authHeaders({ Accept: "application/json, application/problem+json" });
  if (contentType) headers["Content-Type"] = contentType;
  const response = await fetch(path.startsWith("/") ? path : `${API}/${path}`, {
    method, body, headers, signal,
  });
  if (!response.ok) throw await problem(response);
  if (response.status === 204) return null;
  return response.json();
}

async function problem(response) {
  let title = response.statusText;
  let detail = "";
  try {
    const body = await response.json();
    title = body.title || title;
    detail = body.detail || "";
  } catch {
    // not JSON: keep the status line
  }
  const error = new ApiError(response.status, title, detail);
  if (response.status === 401) window.dispatchEvent(new CustomEvent("prreach:unauthorised"));
  return error;
}

export const get = (path, options) => request(path, options);
export const put = (path, value) =>
  request(path, { method: "PUT", body: JSON.stringify(value), contentType: "application/json" });
export const post = (path, body, contentType) =>
  request(path, { method: "POST", body, contentType });
