// Loom viewer: designed and estimated routes of a scene as an orthographic SVG projection.
// Drag (or the arrow buttons) to rotate. The data: <script id="scene-data"> (JSON, metres).
(function () {
  "use strict";
  var svg = document.getElementById("scene3d");
  var source = document.getElementById("scene-data");
  if (!svg || !source) { return; }
  var data = JSON.parse(source.textContent);
  var lines = [];
  data.designed.forEach(function (r) { lines.push({ id: r.id, kind: "designed", points: r.points }); });
  data.estimated.forEach(function (r) { lines.push({ id: r.id, kind: "estimated", points: r.points }); });
  var all = [];
  lines.forEach(function (l) { all = all.concat(l.points); });
  if (!all.length) { return; }
  var centre = [0, 1, 2].map(function (i) {
    return all.reduce(function (s, p) { return s + p[i]; }, 0) / all.length;
  });
  var radius = all.reduce(function (m, p) {
    return Math.max(m, Math.hypot(p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]));
  }, 1e-9);
  var yaw = 30, pitch = -60;
  var W = 640, H = 420, NS = "http://www.w3.org/2000/svg";

  function project(p) {
    var a = yaw * Math.PI / 180, b = pitch * Math.PI / 180;
    var x = p[0] - centre[0], y = p[1] - centre[1], z = p[2] - centre[2];
    var x1 = x * Math.cos(a) - y * Math.sin(a), y1 = x * Math.sin(a) + y * Math.cos(a);
    var y2 = y1 * Math.cos(b) - z * Math.sin(b);
    var s = 0.45 * Math.min(W, H) / radius;
    return [W / 2 + s * x1, H / 2 + s * y2];
  }

  function draw() {
    while (svg.firstChild) { svg.removeChild(svg.firstChild); }
    lines.forEach(function (l) {
      var el = document.createElementNS(NS, "polyline");
      el.setAttribute("class", l.kind);
      el.setAttribute("data-route", l.id);
      el.setAttribute("points", l.points.map(function (p) {
        var q = project(p);
        return q[0].toFixed(1) + "," + q[1].toFixed(1);
      }).join(" "));
      var title = document.createElementNS(NS, "title");
      title.textContent = l.kind + " " + l.id;
      el.appendChild(title);
      svg.appendChild(el);
      if (l.kind === "designed" && l.points.length) {
        var end = project(l.points[l.points.length - 1]);
        var label = document.createElementNS(NS, "text");
        label.setAttribute("x", (end[0] + 6).toFixed(1));
        label.setAttribute("y", end[1].toFixed(1));
        label.textContent = l.id;
        svg.appendChild(label);
      }
    });
  }

  var dragging = null;
  svg.addEventListener("pointerdown", function (e) {
    dragging = [e.clientX, e.clientY];
    svg.setPointerCapture(e.pointerId);
  });
  svg.addEventListener("pointermove", function (e) {
    if (!dragging) { return; }
    yaw += (e.clientX - dragging[0]) * 0.5;
    pitch += (e.clientY - dragging[1]) * 0.5;
    dragging = [e.clientX, e.clientY];
    draw();
  });
  svg.addEventListener("pointerup", function () { dragging = null; });
  document.querySelectorAll("[data-turn]").forEach(function (button) {
    button.addEventListener("click", function () {
      var turn = button.getAttribute("data-turn").split(",").map(Number);
      yaw += turn[0];
      pitch += turn[1];
      draw();
    });
  });
  draw();
})();
