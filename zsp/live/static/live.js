// The live map of `zsp fly --web PORT`: the scenario's airspace, each drone's reservation, and the
// fleet's snapshots pushed by the server (server-sent events on /events), drawn with Leaflet on a
// blank map (no tiles). Vehicles are coloured by their conformance state; the volume of the leg each
// drone is on is highlighted in its reservation; the table lists every drone.
"use strict";

const STATES = {
  conforming: "#1a9850",
  nonconforming: "#ffa500",
  contingent: "#d7191c",
  planned: "#969696",
  ended: "#969696",
};
const RESERVED = { color: "#3182bd", weight: 1, opacity: 0.45, fillOpacity: 0.06 };
const CURRENT = { color: "#3182bd", weight: 2, opacity: 0.9, fillOpacity: 0.28 };
const TRAIL = { color: "#525252", weight: 2.5, opacity: 0.85 };
// At most this many drones get a label beside their marker (more would hide the map).
const LABELLED = 25;

const map = L.map("map", { zoomSnap: 0.1, attributionControl: false });
L.control.scale({ imperial: false }).addTo(map);
for (const [pane, z] of [["nofly", 405], ["airways", 410], ["reservations", 420], ["trails", 430], ["vehicles", 440]]) {
  map.createPane(pane).style.zIndex = z;
}
const reservations = new Map();   // drone -> Map(leg -> [Leaflet layer])
const trails = new Map();         // drone -> L.Polyline
const markers = new Map();        // drone -> L.CircleMarker
let reservationsFetch = null;
let drawn = Promise.resolve();    // snapshots are drawn one after the other, in the order they came
let count = 0;

function airwayStyle(feature) {
  const p = feature.properties;
  if (p.feature === "no-fly") {
    return { pane: "nofly", color: "#cb181d", weight: 1, fillColor: p.ceiling_m === null ? "#fcbba1" : "#fee8c8", fillOpacity: 0.6 };
  }
  return { pane: "airways", color: p.closed ? "#cb181d" : p.colour, weight: p.closed ? 1.5 : 5 - Math.min(p.layer_index, 3),
           dashArray: p.closed ? "2 3" : null, lineCap: "round" };
}

function drawAirspace(airspace) {
  document.getElementById("title").textContent = `zsp fly: ${airspace.name ?? "live map"}`;
  const layer = L.geoJSON(airspace, {
    style: airwayStyle,
    pointToLayer: (feature, latlng) => L.circleMarker(latlng, { pane: "airways", radius: 3, color: "#525252", weight: 1,
                                                                fillColor: "#ffffff", fillOpacity: 1 }),
  }).addTo(map);
  const bounds = layer.getBounds();
  if (bounds.isValid()) map.fitBounds(bounds, { padding: [48, 48] });   // room for the reservations' width
  else map.setView([0, 0], 2);
}

function drawReservations(layer) {
  for (const legs of reservations.values()) for (const shapes of legs.values()) shapes.forEach((s) => s.remove());
  reservations.clear();
  L.geoJSON(layer, { style: () => ({ pane: "reservations", ...RESERVED }) }).eachLayer((shape) => {
    const { drone, leg } = shape.feature.properties;
    if (!reservations.has(drone)) reservations.set(drone, new Map());
    const legs = reservations.get(drone);
    if (!legs.has(leg)) legs.set(leg, []);
    legs.get(leg).push(shape.addTo(map));
  });
}

function fetchReservations() {
  reservationsFetch ??= fetch("/reservations.geojson").then((r) => r.json()).then(drawReservations)
    .finally(() => { reservationsFetch = null; });
  return reservationsFetch;
}

function trailOf(drone) {
  if (!trails.has(drone)) trails.set(drone, L.polyline([], { pane: "trails", ...TRAIL }).addTo(map));
  return trails.get(drone);
}

function drawVehicle(v) {
  const colour = STATES[v.state] ?? STATES.planned;
  let marker = markers.get(v.drone);
  if (v.position === null) {
    if (marker) { marker.remove(); markers.delete(v.drone); }
    return;
  }
  const at = [v.position.lat, v.position.lon];
  const trail = trailOf(v.drone);
  const last = trail.getLatLngs().at(-1);
  if (!last || last.lat !== at[0] || last.lng !== at[1]) trail.addLatLng(at);
  if (!marker) {
    marker = L.circleMarker(at, { pane: "vehicles", radius: 8, color: "#252525", weight: 2, fillOpacity: 1,
                                  className: "vehicle" }).addTo(map);
    if (markers.size < LABELLED) {
      marker.bindTooltip(v.drone, { permanent: true, direction: "right", offset: [9, 0], className: "drone" });
    }
    marker.getElement().dataset.drone = v.drone;
    markers.set(v.drone, marker);
  }
  marker.setLatLng(at).setStyle({ fillColor: colour });
  marker.getElement().dataset.state = v.state;
}

function highlight(vehicles) {
  const current = new Map(vehicles.map((v) => [v.drone, v.leg]));
  for (const [drone, legs] of reservations) {
    for (const [leg, shapes] of legs) shapes.forEach((s) => s.setStyle(current.get(drone) === leg ? CURRENT : RESERVED));
  }
}

function cell(text, className) {
  const td = document.createElement("td");
  td.textContent = text;
  if (className) td.className = className;
  return td;
}

function fixed(value, digits, sign = false) {
  if (value === null || value === undefined) return "–";
  return (sign && value > 0 ? "+" : "") + value.toFixed(digits);
}

function drawTable(vehicles) {
  const rows = vehicles.map((v) => {
    const tr = document.createElement("tr");
    tr.dataset.drone = v.drone;
    const state = cell(v.state, "state");
    state.style.background = STATES[v.state] ?? STATES.planned;
    tr.append(cell(v.drone), state, cell(v.leg ?? "–"), cell(fixed(v.lateness_s, 1, true)),
              cell(v.battery_pct === null ? "–" : `${v.battery_pct} %`), cell(v.mode_name ?? v.mode ?? "–"),
              cell(v.position === null ? "–" : fixed(v.position.age_s, 1)));
    tr.title = v.excursion ? `excursion: ${v.excursion}` : (v.response ? `response: ${v.response}` : "");
    return tr;
  });
  document.querySelector("#fleet tbody").replaceChildren(...rows);
}

function drawSnapshot(snapshot) {
  const seconds = snapshot.utc ?? snapshot.t;
  document.getElementById("clock").textContent = `${new Date(seconds * 1000).toISOString().slice(11, 19)} UTC`;
  const missing = snapshot.vehicles.some((v) => !reservations.has(v.drone));
  snapshot.vehicles.forEach(drawVehicle);
  drawTable(snapshot.vehicles);
  return (missing ? fetchReservations() : Promise.resolve()).catch(() => null).then(() => {
    highlight(snapshot.vehicles);
    document.body.dataset.snapshots = String(++count);
  });
}

function drawTrails(all) {
  for (const [drone, points] of Object.entries(all)) trailOf(drone).setLatLngs(points);
}

function listen() {
  const status = document.getElementById("status");
  const events = new EventSource("/events");
  events.onopen = () => { status.textContent = "live"; status.className = "live"; };
  events.onerror = () => { status.textContent = "reconnecting"; status.className = ""; };
  events.addEventListener("trails", (e) => { drawn = drawn.then(() => drawTrails(JSON.parse(e.data))); });
  events.addEventListener("snapshot", (e) => { drawn = drawn.then(() => drawSnapshot(JSON.parse(e.data))); });
}

document.getElementById("legend").replaceChildren(...["conforming", "nonconforming", "contingent", "planned"].map((s) => {
  const li = document.createElement("li");
  const dot = document.createElement("i");
  dot.style.background = STATES[s];
  li.append(dot, s === "planned" ? "planned or ended" : s);
  return li;
}));
window.zspLive = { map };   // for a console or a test: the page's Leaflet map
fetch("/airspace.geojson").then((r) => r.json()).then(drawAirspace).then(fetchReservations).then(() => {
  document.body.dataset.ready = "true";
  listen();
});
