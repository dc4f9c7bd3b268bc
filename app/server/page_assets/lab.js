/* WMR Trajectory Lab: keyboard, names, live status, chart tables and shortcuts on viser 1.1.1's
   page (inlined by app/server/page.py; docs/page.md). viser's React client owns the DOM: this script only
   adds attributes and its own elements, re-applied after each change of the page, and listens to
   keys before viser does. Everything it offers is on window.wmrLab. */
(function () {
  "use strict";
  if (window.wmrLab && window.wmrLab.ready) return;
  var LAB = (window.wmrLab = window.wmrLab || {});
  LAB.title = document.title;
  // The lab's own query keys (a share link's "?lab=..."): read once here, before viser's client
  // (which reads websocket, playbackPath, darkMode, ... and never "lab") connects.
  LAB.query = new URLSearchParams(window.location.search);
  LAB.param = function (key) {
    return LAB.query.get(key);
  };

  var PASSES = 0;
  var committing = false; // a number box's value is being handed to viser (Enter, leaving the box)
  var LARGE_STEPS = 10; // PageUp / PageDown on a slider

  // -- helpers ---------------------------------------------------------------------------
  function text(el) {
    return (el && el.textContent ? el.textContent : "").replace(/\s+/g, " ").trim();
  }
  function visible(el) {
    if (!el || !el.isConnected) return false;
    if (el.closest('[aria-hidden="true"], [inert]')) return false;
    return el.getClientRects().length > 0 && window.getComputedStyle(el).visibility !== "hidden";
  }
  function setAttr(el, name, value) {
    if (el.getAttribute(name) !== value) el.setAttribute(name, value);
  }
  function isTyping(el) {
    if (!el || el === document.body) return false;
    if (el.isContentEditable) return true;
    var tag = el.tagName;
    if (tag === "TEXTAREA" || tag === "SELECT") return true;
    if (tag === "INPUT") {
      var type = (el.getAttribute("type") || "text").toLowerCase();
      return ["checkbox", "radio", "button", "submit", "range", "hidden"].indexOf(type) < 0;
    }
    return el.getAttribute("role") === "combobox" || el.getAttribute("role") === "listbox";
  }
  function isNumberBox(el) {
    return !!(el && el.tagName === "INPUT" && el.classList.contains("mantine-NumberInput-input"));
  }
  /** The GUI row (viser: a Mantine Flex holding <label for=...> and the control) of a label. */
  function rowOf(label) {
    var p = label.closest(".mantine-Text-root");
    var row = p && p.parentElement && p.parentElement.parentElement;
    return row && row.classList.contains("mantine-Flex-root") ? row : label.closest(".mantine-Flex-root");
  }
  function labelText(label) {
    return text(label);
  }
  /** A control's row by its label's exact text (e.g. "λ [1/s]", "Passcode"). */
  function rowByLabel(name, prefix) {
    var labels = document.querySelectorAll(".mantine-Text-root > label[for]");
    for (var i = 0; i < labels.length; i++) {
      var t = labelText(labels[i]);
      if (prefix ? t.indexOf(name) === 0 : t === name) return rowOf(labels[i]);
    }
    return null;
  }
  function lambdaThumb() {
    var row = rowByLabel("λ [", true);
    return row && visible(row) ? row.querySelector('[role="slider"]') : null;
  }
  function buttonByText(names) {
    var buttons = document.querySelectorAll("button");
    for (var i = 0; i < buttons.length; i++) {
      if (names.indexOf(text(buttons[i])) >= 0 && visible(buttons[i])) return buttons[i];
    }
    return null;
  }

  // -- polite announcements (shortcuts) --------------------------------------------------
  var announcer = null;
  function announce(message) {
    if (!announcer) {
      announcer = document.createElement("div");
      announcer.id = "wmr-announce";
      announcer.className = "wmr-sr-only";
      announcer.setAttribute("aria-live", "polite");
      document.body.appendChild(announcer);
    }
    announcer.textContent = "";
    window.setTimeout(function () {
      announcer.textContent = message;
    }, 30);
  }
  LAB.announce = announce;

  // -- names and roles: one pass over the page, after it changed ---------------------------
  var ICON_NAMES = {
    "tabler-icon-x": "Close",
    "tabler-icon-adjustments": "Viewer settings",
    "tabler-icon-settings": "Viewer settings",
    "tabler-icon-chevron-left": "Collapse",
    "tabler-icon-chevron-right": "Expand",
    "tabler-icon-chevrons-left": "Collapse panel",
    "tabler-icon-chevrons-right": "Expand panel",
    "tabler-icon-arrows-maximize": "Enlarge",
    "tabler-icon-arrows-minimize": "Restore",
    "tabler-icon-share": "Share",
    "tabler-icon-copy": "Copy",
  };
  function iconName(button) {
    var svg = button.querySelector("svg");
    if (!svg) return null;
    var classes = String(svg.getAttribute("class") || "").split(/\s+/);
    for (var i = 0; i < classes.length; i++) {
      if (ICON_NAMES[classes[i]]) return ICON_NAMES[classes[i]];
    }
    for (i = 0; i < classes.length; i++) {
      var m = /^tabler-icon-(.+)$/.exec(classes[i]);
      if (m) return m[1].replace(/-/g, " ");
    }
    return null;
  }

  function nameControls() {
    var labels = document.querySelectorAll(".mantine-Text-root > label[for]");
    for (var i = 0; i < labels.length; i++) {
      var row = rowOf(labels[i]);
      if (!row) continue;
      var name = labelText(labels[i]);
      if (!name) continue;
      var thumbs = row.querySelectorAll('[role="slider"]');
      for (var j = 0; j < thumbs.length; j++) setAttr(thumbs[j], "aria-label", name);
      var inputs = row.querySelectorAll("input:not([type=hidden])");
      for (j = 0; j < inputs.length; j++) {
        var input = inputs[j];
        if (input.labels && input.labels.length && !input.getAttribute("aria-label")) continue;
        setAttr(input, "aria-label", thumbs.length && isNumberBox(input) ? name + ", typed value" : name);
        if (name === "Passcode" && input.type !== "password") {
          input.type = "password"; // never shown on the projected screen
          input.autocomplete = "off";
        }
      }
    }
    var buttons = document.querySelectorAll("button, [role=button]");
    for (i = 0; i < buttons.length; i++) {
      var b = buttons[i];
      if (text(b) || b.getAttribute("aria-label") || b.getAttribute("aria-labelledby") || b.getAttribute("title")) {
        continue;
      }
      var n = b.classList.contains("mantine-Notification-closeButton")
        ? "Close notification"
        : b.classList.contains("mantine-CloseButton-root")
          ? "Close"
          : iconName(b);
      if (n) b.setAttribute("aria-label", n);
    }
    var icons = document.querySelectorAll("svg.tabler-icon:not([aria-hidden])");
    for (i = 0; i < icons.length; i++) {
      icons[i].setAttribute("aria-hidden", "true");
      icons[i].setAttribute("focusable", "false");
    }
    var images = document.querySelectorAll("img:not([alt])");
    for (i = 0; i < images.length; i++) {
      var a = images[i].closest("[title]");
      images[i].setAttribute("alt", a ? a.getAttribute("title") : "");
    }
    var bars = document.querySelectorAll('[role="progressbar"]:not([aria-label])');
    for (i = 0; i < bars.length; i++) {
      var folder = bars[i].closest('.mantine-Paper-root[data-with-border="true"]');
      var head = folder && folder.querySelector("[data-wmr-folder]");
      bars[i].setAttribute("aria-label", (head ? text(head) + " " : "") + "progress");
    }
    var ths = document.querySelectorAll("th:empty");
    for (i = 0; i < ths.length; i++) {
      var hidden = document.createElement("span");
      hidden.className = "wmr-sr-only";
      hidden.textContent = ths[i].cellIndex ? "value" : "quantity"; // the numbers table's two columns
      ths[i].appendChild(hidden);
    }
    var root = document.getElementById("root");
    if (root && !root.getAttribute("role")) root.setAttribute("role", "main"); // the page's one landmark
    if (!document.getElementById("wmr-h1")) {
      var banner = document.createElement("header"); // the page's title, in a landmark of its own
      banner.className = "wmr-sr-only";
      var h1 = document.createElement("h1");
      h1.id = "wmr-h1";
      h1.textContent = LAB.title || "WMR Trajectory Lab";
      banner.appendChild(h1);
      document.body.insertBefore(banner, document.body.firstChild);
    }
  }

  /** viser's folder headers are divs with a click handler: real toggles here. */
  function folders() {
    var chevrons = document.querySelectorAll(
      ".mantine-Paper-root > svg.tabler-icon-chevron-up, .mantine-Paper-root > svg.tabler-icon-chevron-down"
    );
    for (var i = 0; i < chevrons.length; i++) {
      var header = chevrons[i].parentElement;
      if (!header.parentElement || !header.parentElement.classList.contains("mantine-Paper-root")) continue;
      var empty = chevrons[i].style.display === "none";
      var open = chevrons[i].classList.contains("tabler-icon-chevron-up");
      header.setAttribute("data-wmr-folder", "1");
      setAttr(header, "role", "button");
      setAttr(header, "tabindex", empty ? "-1" : "0");
      setAttr(header, "aria-expanded", open && !empty ? "true" : "false");
      if (empty) setAttr(header, "aria-disabled", "true");
      else if (header.hasAttribute("aria-disabled")) header.removeAttribute("aria-disabled");
    }
  }

  var statusEl = null;
  /** The status line (a markdown paragraph "Status: ...") is a polite live region. */
  function liveStatus() {
    var bolds = document.querySelectorAll("p > b:first-child");
    for (var i = 0; i < bolds.length; i++) {
      if (text(bolds[i]) !== "Status:") continue;
      var box = bolds[i].parentElement.parentElement;
      if (!box) continue;
      setAttr(box, "role", "status");
      setAttr(box, "aria-live", "polite");
      setAttr(box, "aria-atomic", "true");
      if (!box.id) box.id = "wmr-status";
      statusEl = box;
      return;
    }
  }
  LAB.status = function () {
    return statusEl && statusEl.isConnected ? text(statusEl) : "";
  };

  // -- charts and the 3D view: text alternatives -----------------------------------------
  function uplots() {
    var t = window.__viserTestpoints;
    return t && t.uplots ? Object.values(t.uplots) : [];
  }
  function fmt(v) {
    if (v === null || v === undefined || !isFinite(v)) return "–";
    if (v === 0) return "0";
    var a = Math.abs(v);
    return a >= 1e4 || a < 1e-3 ? v.toExponential(2) : String(Number(v.toPrecision(3)));
  }
  function chartOf(root) {
    var list = uplots();
    for (var i = 0; i < list.length; i++) if (list[i].chart && list[i].chart.root === root) return list[i].chart;
    return null;
  }
  function chartTitle(chart) {
    return text(chart.root.querySelector(".u-title")) || "chart";
  }
  function seriesLabel(chart, k) {
    var s = chart.series[k];
    return String((s && s.label) || "series " + k).replace(/<[^>]*>/g, "");
  }
  /** One sentence per series: where it starts and ends, and its largest magnitude. */
  function chartSummary(chart) {
    var x = chart.data[0] || [];
    if (!x.length) return chartTitle(chart) + ": no data.";
    var parts = [];
    for (var k = 1; k < chart.data.length; k++) {
      var y = chart.data[k] || [];
      var peak = null,
        at = null,
        first = null,
        last = null;
      for (var i = 0; i < y.length; i++) {
        var v = y[i];
        if (v === null || v === undefined || !isFinite(v)) continue;
        if (first === null) first = v;
        last = v;
        if (peak === null || Math.abs(v) > Math.abs(peak)) {
          peak = v;
          at = x[i];
        }
      }
      if (first === null) continue;
      parts.push(
        seriesLabel(chart, k) + " from " + fmt(first) + " to " + fmt(last) + ", largest " + fmt(peak) + " at " + fmt(at) + " s"
      );
    }
    return (
      chartTitle(chart) + " over " + fmt(x[0]) + " to " + fmt(x[x.length - 1]) + " s: " + parts.join("; ") + "."
    );
  }
  LAB.chartSummary = function (title) {
    var list = uplots();
    for (var i = 0; i < list.length; i++) if (chartTitle(list[i].chart) === title) return chartSummary(list[i].chart);
    return null;
  };

  function describeCharts() {
    var roots = document.querySelectorAll(".uplot");
    for (var i = 0; i < roots.length; i++) {
      var root = roots[i];
      var chart = chartOf(root);
      var canvas = root.querySelector("canvas");
      if (!chart || !canvas) continue;
      if (!root.querySelector(".u-title")) {
        // the playback-time strip: no data of its own
        setAttr(canvas, "role", "img");
        setAttr(canvas, "aria-label", "Playback time marker");
        continue;
      }
      setAttr(canvas, "role", "img");
      setAttr(canvas, "aria-label", chartSummary(chart));
      if (!root.querySelector(".wmr-sr-button")) {
        var b = document.createElement("button");
        b.type = "button";
        b.className = "wmr-sr-button";
        b.textContent = "Data table: " + chartTitle(chart);
        b.addEventListener("click", function (ev) {
          var c = chartOf(ev.currentTarget.closest(".uplot"));
          if (c) showTable(c, ev.currentTarget);
        });
        root.appendChild(b);
      }
    }
    var canvases = document.querySelectorAll("canvas");
    for (i = 0; i < canvases.length; i++) {
      var cv = canvases[i];
      if (cv.closest(".uplot")) continue;
      if (!cv.width || !cv.height) {
        setAttr(cv, "aria-hidden", "true");
        continue;
      }
      setAttr(cv, "role", "img");
      var status = LAB.status();
      setAttr(
        cv,
        "aria-label",
        "3D view of the run: the tricycle, its desired path r_d(t) and the actual path of the mass centre c(t). " +
          (status || "")
      );
    }
  }

  // -- the software-rendering notice: one small line instead of a toast over the legend ----
  function softwareNotice() {
    var note = document.getElementById("wmr-soft-gl");
    if (!note) {
      if (!document.getElementById("webgl-software-rendering")) return;
      note = document.createElement("div");
      note.id = "wmr-soft-gl";
      note.setAttribute("role", "note");
      note.textContent = "Software rendering (no GPU acceleration): the 3D view may be slow.";
    }
    // at the foot of the 3D view, wherever the docked columns leave it
    var home = document.body;
    var canvases = document.querySelectorAll("canvas");
    for (var i = 0; i < canvases.length; i++) {
      if (!canvases[i].closest(".uplot") && canvases[i].width > 0) {
        home = canvases[i].parentElement;
        break;
      }
    }
    if (note.parentElement !== home) home.appendChild(note);
  }

  // -- a phone: the charts stay in sight above the controls ---------------------------------
  // viser puts every panel in one bottom sheet on a phone: the controls, then the 3D legend and
  // the charts, folded, about 950 px below λ. Here the charts' section opens once and sticks at
  // the sheet's top (app/server/page_assets/lab.css), scrolled to the error chart, so λ and its effect
  // are on screen together; the sheet scrolls the controls below it.
  var PHONE_QUERY = window.matchMedia ? window.matchMedia("(max-width: 36em)") : null;
  var phoneDone = false;
  function phoneSheet() {
    if (!PHONE_QUERY || !PHONE_QUERY.matches) return;
    var title = null;
    var titles = document.querySelectorAll(".u-title");
    for (var i = 0; i < titles.length; i++) if (text(titles[i]).indexOf("Tracking error") === 0) title = titles[i];
    var section = title && title.closest(".mantine-Tabs-root");
    var pane = section && section.parentElement;
    var sheet = pane && pane.parentElement;
    if (!sheet) return;
    setAttr(pane, "data-wmr-plots-pane", "1");
    setAttr(sheet, "data-wmr-sheet", "1");
    var header = section.querySelector(":scope > [role=button]");
    var body = header && header.nextElementSibling;
    if (!phoneDone && header && body && body.style.display === "none") {
      phoneDone = true;
      header.click(); // open once; the user may fold it again
    }
    if (body && body.style.display !== "none" && !pane.getAttribute("data-wmr-scrolled")) {
      // once, after the section opened (its height grows for 200 ms): the error chart at the top
      var chart = title.closest(".uplot-container") || title.closest(".uplot");
      var off = chart ? chart.getBoundingClientRect().top - pane.getBoundingClientRect().top : 0;
      if (chart && chart.getBoundingClientRect().height > 0 && pane.scrollHeight > pane.clientHeight) {
        pane.scrollTop += off;
        if (Math.abs(chart.getBoundingClientRect().top - pane.getBoundingClientRect().top) < 2) {
          pane.setAttribute("data-wmr-scrolled", "1");
        } else {
          schedule();
        }
      } else {
        schedule();
      }
    }
    // the sweep's colour bar (a floating panel on a desktop) is folded in the sheet: open it once
    var bar = document.querySelector(".wmr-cbar");
    var barSection = bar && bar.closest(".mantine-Tabs-root");
    if (barSection && !barSection.getAttribute("data-wmr-opened")) {
      var barHeader = barSection.querySelector(":scope > [role=button]");
      var barBody = barHeader && barHeader.nextElementSibling;
      if (barHeader && barBody) {
        barSection.setAttribute("data-wmr-opened", "1");
        if (barBody.style.display === "none") barHeader.click();
      }
    }
    var scroller = sheet.closest(".mantine-ScrollArea-viewport");
    if (scroller) {
      // what focus scrolls to lands below the sticky charts, not under them
      var pad = Math.round(pane.getBoundingClientRect().height) + "px";
      if (scroller.style.scrollPaddingTop !== pad) scroller.style.scrollPaddingTop = pad;
    }
  }

  // -- dialogs: the keyboard help, a chart's data table -----------------------------------
  var openDialog = null;
  function closeDialog() {
    if (!openDialog) return;
    var d = openDialog;
    openDialog = null;
    d.backdrop.remove();
    if (d.back && d.back.isConnected) d.back.focus();
  }
  function dialog(title, body, back) {
    closeDialog();
    var backdrop = document.createElement("div");
    backdrop.className = "wmr-backdrop";
    var box = document.createElement("div");
    box.className = "wmr-dialog";
    box.setAttribute("role", "dialog");
    box.setAttribute("aria-modal", "true");
    box.setAttribute("aria-labelledby", "wmr-dialog-title");
    var h = document.createElement("h2");
    h.id = "wmr-dialog-title";
    h.textContent = title;
    box.appendChild(h);
    box.appendChild(body);
    var close = document.createElement("button");
    close.type = "button";
    close.textContent = "Close";
    close.addEventListener("click", closeDialog);
    box.appendChild(close);
    backdrop.appendChild(box);
    backdrop.addEventListener("mousedown", function (ev) {
      if (ev.target === backdrop) closeDialog();
    });
    document.body.appendChild(backdrop);
    openDialog = { backdrop: backdrop, box: box, back: back || document.activeElement };
    close.focus();
    return box;
  }
  LAB.closeDialog = closeDialog;

  var KEYS = [
    ["Tab, Shift+Tab", "the next or previous control: the controls first, then the 3D view's legend, then the charts"],
    ["Enter or Space", "on a folder's title: open or close it; on a button: press it"],
    ["Arrow keys", "on a slider: one step; Home and End: its ends"],
    ["Page Up, Page Down", "on a slider: ten steps"],
    ["Typing a number", "runs when you press Enter or leave the box"],
    ["K or P", "play or pause the playback"],
    ["[ and ]", "λ one step down or up"],
    ["?", "this help"],
    ["Escape", "close this help or a data table"],
  ];
  function showHelp() {
    var dl = document.createElement("dl");
    for (var i = 0; i < KEYS.length; i++) {
      var dt = document.createElement("dt");
      dt.textContent = KEYS[i][0];
      var dd = document.createElement("dd");
      dd.textContent = KEYS[i][1];
      dl.appendChild(dt);
      dl.appendChild(dd);
    }
    var p = document.createElement("p");
    p.textContent =
      "The shortcuts never act while you type in a box. Each chart has a 'Data table' button, reached with Tab.";
    var wrap = document.createElement("div");
    wrap.appendChild(dl);
    wrap.appendChild(p);
    dialog("Keyboard help", wrap);
  }
  LAB.showHelp = showHelp;

  var MAX_ROWS = 60;
  function showTable(chart, back) {
    var x = chart.data[0] || [];
    var n = x.length;
    var stride = Math.max(1, Math.ceil(n / MAX_ROWS));
    var table = document.createElement("table");
    var caption = document.createElement("caption");
    caption.className = "wmr-sr-only";
    caption.textContent = chartTitle(chart);
    table.appendChild(caption);
    var thead = document.createElement("thead");
    var tr = document.createElement("tr");
    for (var k = 0; k < chart.data.length; k++) {
      var th = document.createElement("th");
      th.scope = "col";
      th.textContent = seriesLabel(chart, k);
      tr.appendChild(th);
    }
    thead.appendChild(tr);
    table.appendChild(thead);
    var tbody = document.createElement("tbody");
    for (var i = 0; i < n; i += stride) {
      var row = document.createElement("tr");
      for (k = 0; k < chart.data.length; k++) {
        var cell = document.createElement(k === 0 ? "th" : "td");
        if (k === 0) cell.scope = "row";
        cell.textContent = fmt((chart.data[k] || [])[i]);
        row.appendChild(cell);
      }
      tbody.appendChild(row);
    }
    table.appendChild(tbody);
    var wrap = document.createElement("div");
    var p = document.createElement("p");
    p.textContent = chartSummary(chart) + (stride > 1 ? " Every " + stride + "th of " + n + " points." : "");
    wrap.appendChild(p);
    wrap.appendChild(table);
    dialog("Data: " + chartTitle(chart), wrap, back);
  }
  LAB.showTable = function (title) {
    var list = uplots();
    for (var i = 0; i < list.length; i++) if (chartTitle(list[i].chart) === title) return showTable(list[i].chart);
  };

  // -- the Tab order: the controls, then the rest (legend, 3D view), then the charts --------
  var TABBABLE =
    'a[href], button, input:not([type="hidden"]), select, textarea, [tabindex], [contenteditable="true"]';
  function regionRank(el) {
    var leaf = el.closest("[data-dock-leaf]");
    if (leaf && leaf.querySelector('[role="tab"][title="Plots"]')) return 2;
    if (el.closest(".uplot")) return 2;
    if (leaf && leaf.getAttribute("data-dock-edge") === "right") return 0;
    var run = rowByLabel("Run");
    if (run && leaf && leaf.contains(run)) return 0;
    return 1;
  }
  function tabbables() {
    var all = document.querySelectorAll(TABBABLE);
    var out = [];
    for (var i = 0; i < all.length; i++) {
      var el = all[i];
      if (el.tabIndex < 0 || el.disabled || !visible(el)) continue;
      if (el.closest(".wmr-backdrop")) continue;
      if (el.type === "radio" && !el.checked) continue;
      out.push({ el: el, rank: regionRank(el), i: i });
    }
    out.sort(function (a, b) {
      return a.rank - b.rank || a.i - b.i;
    });
    return out.map(function (o) {
      return o.el;
    });
  }
  LAB.tabOrder = tabbables;
  function moveFocus(ev) {
    if (openDialog) {
      // keep Tab inside the dialog
      var inside = openDialog.box.querySelectorAll("button, [tabindex]");
      if (inside.length === 1) {
        ev.preventDefault();
        inside[0].focus();
      }
      return;
    }
    if (document.querySelector('[role="dialog"][aria-modal="true"]')) return; // viser's own modal
    var active = document.activeElement;
    if (active && active.getAttribute("aria-expanded") === "true" && active.getAttribute("role") === "combobox") return;
    var list = tabbables();
    if (!list.length) return;
    var at = list.indexOf(active);
    if (at < 0 && active && active !== document.body) return; // a popover, a menu: its own keys
    var next = at < 0 ? (ev.shiftKey ? list.length - 1 : 0) : at + (ev.shiftKey ? -1 : 1);
    next = (next + list.length) % list.length;
    ev.preventDefault();
    list[next].focus();
  }

  // -- keys --------------------------------------------------------------------------------
  function sleep0() {
    return new Promise(function (resolve) {
      window.setTimeout(resolve, 0);
    });
  }
  function press(el, key) {
    el.dispatchEvent(new KeyboardEvent("keydown", { key: key, code: key, bubbles: true, cancelable: true }));
  }
  async function largeStep(thumb, up) {
    var key = up ? "ArrowRight" : "ArrowLeft";
    for (var i = 0; i < LARGE_STEPS; i++) {
      var before = thumb.getAttribute("aria-valuenow");
      press(thumb, key);
      await sleep0(); // Mantine steps from the value it last rendered
      if (thumb.getAttribute("aria-valuenow") === before) break; // at its end
    }
  }
  LAB.largeStep = largeStep;
  function commit(input) {
    if (input.getAttribute("data-wmr-pending") !== "1") return;
    input.removeAttribute("data-wmr-pending");
    committing = true;
    // viser's number field focuses the box when it reformats the value: a box being left keeps
    // its focus where the user moved it.
    input.focus = function () {};
    try {
      input.dispatchEvent(new Event("input", { bubbles: true }));
    } finally {
      committing = false;
      delete input.focus;
    }
  }
  function playPause() {
    var b = buttonByText(["Play", "Pause"]);
    if (!b) return false;
    var was = text(b);
    b.click();
    announce(was === "Play" ? "Playing" : "Paused");
    return true;
  }
  LAB.playPause = playPause;
  function stepLambda(up) {
    var thumb = lambdaThumb();
    if (!thumb) return false;
    press(thumb, up ? "ArrowRight" : "ArrowLeft");
    window.setTimeout(function () {
      announce("λ " + thumb.getAttribute("aria-valuenow"));
    }, 50);
    return true;
  }
  LAB.stepLambda = stepLambda;

  // A number box runs when the user presses Enter or leaves it, not on every keystroke: viser
  // sends each keystroke's value ("0" on the way to "0.5"). Its input events stop here until then.
  window.addEventListener(
    "input",
    function (ev) {
      if (!committing && isNumberBox(ev.target)) {
        ev.stopImmediatePropagation();
        ev.target.setAttribute("data-wmr-pending", "1");
      }
    },
    true
  );
  window.addEventListener(
    "focusout",
    function (ev) {
      if (isNumberBox(ev.target)) commit(ev.target);
    },
    true
  );
  window.addEventListener(
    "keydown",
    function (ev) {
      var t = ev.target;
      if (isNumberBox(t)) {
        if (ev.key === "Enter") {
          commit(t);
          return;
        }
        // Editing keys reach the box but not viser's number field (react-number-format): it takes
        // the caret of a key's press for the change of its input event, so held-back input events
        // would be misread when they are handed over at once.
        var mod = ev.ctrlKey || ev.metaKey;
        if (!mod && !ev.altKey && ev.key.length === 1 && !/[0-9.,+\-eE]/.test(ev.key)) {
          ev.preventDefault(); // not part of a number (a shortcut's letter, say): not typed
          ev.stopImmediatePropagation();
          return;
        }
        if ((!mod && (ev.key.length === 1 || ev.key === "Backspace" || ev.key === "Delete")) ||
            (mod && /^[vxzy]$/i.test(ev.key))) {
          ev.stopImmediatePropagation();
          return;
        }
      }
      if (ev.key === "Escape" && openDialog) {
        ev.preventDefault();
        ev.stopPropagation();
        closeDialog();
        return;
      }
      if (ev.key === "Tab" && !ev.altKey && !ev.ctrlKey && !ev.metaKey) {
        moveFocus(ev);
        return;
      }
      if (t && t.getAttribute && t.getAttribute("role") === "slider" && (ev.key === "PageUp" || ev.key === "PageDown")) {
        ev.preventDefault();
        ev.stopPropagation();
        largeStep(t, ev.key === "PageUp");
        return;
      }
      if (t && t.getAttribute && t.getAttribute("data-wmr-folder") && (ev.key === "Enter" || ev.key === " ")) {
        ev.preventDefault();
        t.click();
        return;
      }
      // Lecture shortcuts: never while typing in a box, never with a modifier.
      if (ev.ctrlKey || ev.metaKey || ev.altKey || isTyping(t) || openDialog) return;
      var key = ev.key;
      if (key === "?") {
        ev.preventDefault();
        showHelp();
      } else if (key === "k" || key === "K" || key === "p" || key === "P") {
        if (playPause()) ev.preventDefault();
      } else if (key === "[" || key === "]") {
        if (stepLambda(key === "]")) ev.preventDefault();
      }
    },
    true
  );

  // -- tooltips left behind ----------------------------------------------------------------
  // A control's tooltip (its hint) opens on hover and on focus. A mouse click focuses the control,
  // so its tooltip stayed after the pointer left, over the controls below, until focus moved on;
  // and when the server rebuilt the controls under the pointer (the Lecture layout switch moves
  // the Run field) the control now in its place never heard the pointer leave. On a pointer move,
  // a tooltip whose control is neither under the pointer nor focused from the keyboard
  // (:focus-visible, where the hint is what a keyboard user reads) gets the leave it missed.
  function releaseTooltips() {
    var tips = document.querySelectorAll('[role="tooltip"]');
    for (var i = 0; i < tips.length; i++) {
      var id = tips[i].id;
      if (!id) continue;
      var anchors = document.querySelectorAll("[aria-describedby]");
      for (var j = 0; j < anchors.length; j++) {
        var a = anchors[j];
        if (a.getAttribute("aria-describedby") !== id || a.matches(":hover")) continue;
        var focused = document.activeElement;
        if (focused && a.contains(focused) && focused.matches(":focus-visible")) continue;
        a.dispatchEvent(new MouseEvent("mouseleave", { relatedTarget: document.body }));
      }
    }
  }
  var releasing = false;
  window.addEventListener(
    "pointermove",
    function () {
      if (releasing || !document.querySelector('[role="tooltip"]')) return;
      releasing = true;
      window.requestAnimationFrame(function () {
        releasing = false;
        releaseTooltips();
      });
    },
    { passive: true, capture: true }
  );
  LAB.releaseTooltips = releaseTooltips;

  // -- the passes --------------------------------------------------------------------------
  function pass() {
    PASSES++;
    if (document.title !== LAB.title && LAB.title) document.title = LAB.title;
    try {
      nameControls();
      folders();
      liveStatus();
      describeCharts();
      softwareNotice();
      phoneSheet();
    } catch (err) {
      if (window.console) console.warn("wmr-lab page pass failed", err);
    }
  }
  LAB.pass = pass;
  LAB.passes = function () {
    return PASSES;
  };
  var scheduled = false;
  function schedule() {
    if (scheduled) return;
    scheduled = true;
    window.setTimeout(function () {
      scheduled = false;
      pass();
    }, 120);
  }
  function start() {
    new MutationObserver(schedule).observe(document.documentElement, {
      childList: true,
      subtree: true,
      characterData: true,
      attributes: true,
      attributeFilter: ["class", "aria-label", "type"],
    });
    pass();
    LAB.ready = true;
  }
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
