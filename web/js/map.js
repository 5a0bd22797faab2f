// The vehicle and assessment map: Leaflet vector layers in WGS84 on a plain background (no
// tiles), over the hazard map the service renders (one image per outcome, with a legend).

import { get } from "./api.js";
import { h } from "./dom.js";

// Okabe-Ito colours (colour-blind safe), distinct from the hazard palette (cividis).
export const CAUSE_COLOURS = { rotor: "#0072b2", sensor: "#009e73", wind: "#d55e00" };
const MISSION_COLOUR = "#000000";
const TRACK_COLOUR = "#cc79a7";
const TRACK_POINTS = 5000;

export class MissionMap {
  constructor(element) {
    this.element = element;
    // No zoom animation: a view left mid-animation would have Leaflet finish it on a removed map.
    this.map = L.map(element, { attributionControl: false, zoomSnap: 0.25, zoomAnimation: false });
    this.map.setView([39.9469, -75.1524], 15);
    this.hazardLayers = {};
    this.mission = L.featureGroup().addTo(this.map);
    this.footprints = L.featureGroup().addTo(this.map);
    this.track = L.polyline([], { color: TRACK_COLOUR, weight: 3 }).addTo(this.map);
    this.vehicle = null;
    this.fitted = false;
    this.removed = false; // a view's late answers may arrive after it was left
    this.geometry = null;
    this.centres = []; // each footprint's window and centre, for the vehicle's window
    this.element.dataset.footprints = "0";
    this.element.dataset.mission = "0";
  }

  // The hazard map assessment `assessmentId` was scored on: one overlay per outcome behind a
  // person / building toggle, `outcome`'s shown first, with a legend.
  async showHazard(assessmentId, outcome = "person") {
    const meta = await get(`assessments/${assessmentId}/hazard-map`);
    if (this.removed) return;
    const bounds = L.latLngBounds(meta.bounds);
    const overlays = {};
    for (const [name, layer] of Object.entries(meta.layers)) {
      overlays[name] = L.imageOverlay(layer.image, bounds, {
        opacity: 0.75, className: "hazard-image", alt: `${name} hazard map`,
      });
    }
    this.hazardLayers = overlays;
    (overlays[outcome] || Object.values(overlays)[0])?.addTo(this.map);
    L.control.layers(overlays, {}, { collapsed: false, position: "topright" }).addTo(this.map);
    const legend = L.control({ position: "bottomright" });
    legend.onAdd = () => legendElement(meta, this.shownOutcome());
    legend.addTo(this.map);
    this.map.on("baselayerchange", () => this.element.querySelector(".legend")?.replaceWith(
      legendElement(meta, this.shownOutcome())));
    if (!this.fitted) this.map.fitBounds(bounds);
    this.element.dataset.hazard = meta.name;
  }

  shownOutcome() {
    return Object.keys(this.hazardLayers).find((o) => this.map.hasLayer(this.hazardLayers[o]));
  }

  // The mission (line and waypoints) and its reach-set footprints from an assessment's
  // GeoJSON; `window` limits the footprints to one window (null: all of them).
  showGeometry(geometry, window = null) {
    if (this.removed) return;
    this.geometry = geometry;
    this.centres = geometry.features.filter((f) => f.properties.kind === "footprint").map((f) => ({
      window: f.properties.window, centre: L.geoJSON(f).getBounds().getCenter(),
    }));
    this.mission.clearLayers();
    const route = L.geoJSON(geometry, {
      filter: (feature) => feature.properties.kind === "mission",
      style: { color: MISSION_COLOUR, weight: 2, dashArray: "6 4", className: "mission-route" },
    }).addTo(this.mission);
    for (const line of route.getLayers()) {
      for (const latlng of line.getLatLngs()) {
        L.circleMarker(latlng, {
          radius: 4, color: MISSION_COLOUR, weight: 1.5, fillColor: "#ffffff", fillOpacity: 1,
        }).addTo(this.mission);
      }
    }
    this.element.dataset.mission = String(route.getLayers().length);
    this.window = undefined; // new footprints: redraw whichever window is asked for
    this.showWindow(window);
    if (!this.fitted && this.mission.getLayers().length) {
      this.map.fitBounds(this.mission.getBounds().pad(0.3));
      this.fitted = true;
    }
  }

  showWindow(window) {
    if (!this.geometry || window === this.window) return;
    this.window = window;
    this.footprints.clearLayers();
    L.geoJSON(this.geometry, {
      filter: (f) => f.properties.kind === "footprint"
        && (window === null || f.properties.window === window),
      style: (f) => ({
        color: CAUSE_COLOURS[f.properties.cause] || "#555555", weight: 1.5,
        className: `footprint cause-${f.properties.cause}`,
        fillOpacity: window === null ? 0.05 : 0.2, opacity: 0.9,
      }),
      onEachFeature: (f, layer) => layer.bindTooltip(
        `${f.properties.cause} reach-set footprint, window ${f.properties.window} (${f.properties.stage})`),
    }).addTo(this.footprints);
    this.element.dataset.footprints = String(this.footprints.getLayers()[0]?.getLayers().length || 0);
  }

  // The window whose footprints lie nearest the vehicle (the one it is flying in).
  nearestWindow(latlng) {
    let best = null;
    let bestDistance = Infinity;
    for (const { window, centre } of this.centres) {
      const distance = this.map.distance(latlng, centre);
      if (distance < bestDistance) {
        bestDistance = distance;
        best = window;
      }
    }
    return best;
  }

  showVehicle(position) {
    if (!position || this.removed) return;
    const latlng = L.latLng(position.latitude_deg, position.longitude_deg);
    const points = this.track.getLatLngs();
    if (!points.length || !points[points.length - 1].equals(latlng)) {
      this.track.addLatLng(latlng);
      if (points.length > TRACK_POINTS) this.track.setLatLngs(points.slice(-TRACK_POINTS));
    }
    if (!this.vehicle) {
      this.vehicle = L.circleMarker(latlng, {
        radius: 7, color: "#000000", weight: 2, fillColor: "#f0e442", fillOpacity: 1,
      }).addTo(this.map);
    }
    this.vehicle.setLatLng(latlng).bindTooltip(`${position.altitude_m.toFixed(0)} m`);
    if (this.geometry) this.showWindow(this.nearestWindow(latlng));
    this.element.dataset.vehicle = "1";
  }

  invalidate() {
    if (!this.removed) this.map.invalidateSize();
  }

  remove() {
    this.removed = true;
    this.map.remove();
  }
}

function legendElement(meta, outcome) {
  const layer = meta.layers[outcome] || Object.values(meta.layers)[0];
  const gradient = `linear-gradient(to right, ${meta.palette.join(", ")})`;
  return h("div", { class: "legend", "data-testid": "map-legend" },
    h("div", { class: "legend-title" }, layer.title),
    h("div", { class: "legend-bar", style: `background: ${gradient}` }),
    h("div", { class: "legend-scale" },
      h("span", {}, layer.min.toPrecision(2)), h("span", {}, layer.max.toPrecision(2))),
    h("div", { class: "legend-units" }, layer.units),
    h("div", { class: "legend-causes" },
      Object.entries(CAUSE_COLOURS).map(([cause, colour]) =>
        h("span", {}, h("i", { style: `border-color: ${colour}` }), cause))),
  );
}
