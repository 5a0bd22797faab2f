// Numbers with units and sensible precision; times in the viewer's local time zone.

const timeFormat = new Intl.DateTimeFormat(undefined, {
  hour: "2-digit", minute: "2-digit", second: "2-digit", hour12: false,
});
const dateTimeFormat = new Intl.DateTimeFormat(undefined, {
  year: "numeric", month: "short", day: "2-digit",
  hour: "2-digit", minute: "2-digit", second: "2-digit", hour12: false,
});

export const DASH = "–";

// A probability per flight: 3 significant digits, scientific below 0.001.
export function probability(value) {
  if (value === null || value === undefined || !Number.isFinite(value)) return DASH;
  if (value === 0) return "0";
  return Math.abs(value) < 1e-3 ? value.toExponential(2) : value.toPrecision(3);
}

// A probability close to 1 (success): enough decimals to show how far from 1 it is.
export function nearOne(value) {
  if (value === null || value === undefined || !Number.isFinite(value)) return DASH;
  const gap = 1 - value;
  if (gap <= 0) return "1";
  return value.toFixed(Math.min(12, Math.max(3, Math.ceil(-Math.log10(gap)) + 2)));
}

// A latency or duration in seconds, shown in ms below 1 s.
export function duration(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return DASH;
  if (Math.abs(seconds) < 1) return `${Math.round(seconds * 1000)} ms`;
  if (Math.abs(seconds) < 600) return `${seconds.toFixed(1)} s`;
  return `${Math.floor(seconds / 60)} min ${Math.round(seconds % 60)} s`;
}

export function metres(value, digits = 0) {
  return Number.isFinite(value) ? `${value.toFixed(digits)} m` : DASH;
}

export function degrees(value) {
  return Number.isFinite(value) ? `${value.toFixed(6)}°` : DASH;
}

export function localTime(iso) {
  return iso ? timeFormat.format(new Date(iso)) : DASH;
}

export function localDateTime(iso) {
  return iso ? dateTimeFormat.format(new Date(iso)) : DASH;
}

export function percentChange(before, after) {
  if (!(before > 0) || !Number.isFinite(after)) return "";
  const change = (after - before) / before;
  return `${change >= 0 ? "+" : ""}${(change * 100).toFixed(1)} %`;
}
