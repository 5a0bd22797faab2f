// The live feed: /api/v1/events/stream (Server-Sent Events) read with fetch, so the bearer
// token goes in a header (EventSource cannot send one).  One stream per tab; it reconnects by
// itself and resumes after the last event it delivered (Last-Event-ID), so a service restart
// loses nothing.

import { API, authHeaders, get } from "./api.js";

const RETRY_FIRST_MS = 250;
const RETRY_MAX_MS = 4000;

export class LiveFeed extends EventTarget {
  constructor() {
    super();
    this.lastId = null;
    this.state = "idle"; // idle | connecting | live | retrying
    this.controller = null;
    this.retryMs = RETRY_FIRST_MS;
    this.ready = null;
  }

  // Start from the newest recorded event; resolves once that point is fixed, so a view that
  // loads its history afterwards and then listens misses nothing.
  start() {
    if (this.ready) return this.ready;
    this.ready = get("events?limit=1").then((page) => {
      this.lastId = page.items.length ? page.items[0].id : 0;
      this.run();
    }, (error) => {
      this.ready = null; // the next start tries again
      throw error;
    });
    return this.ready;
  }

  stop() {
    this.controller?.abort();
    this.controller = null;
    this.ready = null;
    this.setState("idle");
  }

  subscribe(listener) {
    const handler = (event) => listener(event.detail);
    this.addEventListener("event", handler);
    return () => this.removeEventListener("event", handler);
  }

  setState(state) {
    this.state = state;
    this.dispatchEvent(new CustomEvent("state", { detail: state }));
  }

  async run() {
    while (this.ready) {
      const controller = new AbortController();
      this.controller = controller;
      this.setState("connecting");
      try {
        await this.read(controller.signal);
      } catch (error) {
        if (controller.signal.aborted) return;
        if (error.status === 401) {
          window.dispatchEvent(new CustomEvent("prreach:unauthorised"));
          return;
        }
      }
      if (controller.signal.aborted) return;
      this.setState("retrying");
      await new Promise((resolve) => setTimeout(resolve, this.retryMs));
      this.retryMs = Math.min(this.retryMs * 2, RETRY_MAX_MS);
    }
  }

  async read(signal) {
    const headers = authHeaders({ Accept: "text/event-stream" });
    if (this.lastId !== null) headers["Last-Event-ID"] = String(this.lastId);
    const response = await fetch(`${API}/events/stream`, { headers, signal, cache: "no-store" });
    if (!response.ok) throw Object.assign(new Error(`stream: HTTP ${response.status}`), {
      status: response.status,
    });
    this.setState("live");
    this.retryMs = RETRY_FIRST_MS;
    const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
    let buffer = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) return;
      buffer += value;
      const blocks = buffer.split(/\r\n\r\n|\n\n|\r\r/);
      buffer = blocks.pop();
      for (const block of blocks) this.dispatch(parseBlock(block));
    }
  }

  dispatch(message) {
    if (message.data === null) return; // a comment (keep-alive ping)
    if (message.id !== null) this.lastId = Number(message.id);
    let event;
    try {
      event = JSON.parse(message.data);
    } catch {
      return;
    }
    this.dispatchEvent(new CustomEvent("event", { detail: event }));
  }
}

// One SSE message block: its id and its (joined) data lines; comments and other fields ignored.
function parseBlock(block) {
  const message = { id: null, data: null };
  for (const line of block.split(/\r\n|\n|\r/)) {
    if (!line || line.startsWith(":")) continue;
    const colon = line.indexOf(":");
    const field = colon < 0 ? line : line.slice(0, colon);
    const value = colon < 0 ? "" : line.slice(colon + 1).replace(/^ /, "");
    if (field === "id") message.id = value;
    else if (field === "data") message.data = message.data === null ? value : `${message.data}\n${value}`;
  }
  return message;
}

export const live = new LiveFeed();
