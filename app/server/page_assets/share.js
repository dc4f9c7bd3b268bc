/* WMR Trajectory Lab: the share link's page part (inlined by app/server/page.py after lab.js;
   docs/share-link.md). When the page loads, before viser's client connects:
   * the page's own address (and whether the clipboard API is there) goes to localStorage under
     "wmr-lab.page", so the server writes links to the address this browser used;
   * a share link's "?lab=<value>" goes to localStorage under "wmr-lab.link", which the server
     reads (and removes) when the tab connects (app/tab/store.py), and "lab" leaves the address bar
     (history.replaceState), so a reload does not apply it again.
   The "Copy link" button copies the "Share link" box's text: with the clipboard API where the page is a
   secure context (https, localhost), else by selecting the box's text and the browser's copy
   command; the text stays selected in the box either way. viser writes its keys with the prefix
   "viser-user:" (viser 1.1.1's LocalStorageHandle). */
(function () {
  "use strict";
  var LAB = (window.wmrLab = window.wmrLab || {});
  if (LAB.share) return;
  var PREFIX = "viser-user:";
  var KEY = "lab";
  var share = (LAB.share = { copied: null });

  function store(key, value) {
    try {
      window.localStorage.setItem(PREFIX + key, value);
      return true;
    } catch (err) {
      return false; // storage blocked: the server then keeps its start scenario
    }
  }

  var params = new URLSearchParams(window.location.search);
  var base = window.location.origin + window.location.pathname;
  store("wmr-lab.page", JSON.stringify({ base: base, secure: !!window.isSecureContext }));
  share.incoming = params.get(KEY);
  if (share.incoming !== null) {
    store("wmr-lab.link", share.incoming);
    params.delete(KEY);
    var rest = params.toString();
    try {
      window.history.replaceState(window.history.state, "", base + (rest ? "?" + rest : "") + window.location.hash);
    } catch (err) {
      /* an address the browser will not rewrite: a reload then opens the link again */
    }
  }

  function text(el) {
    return (el && el.textContent ? el.textContent : "").replace(/\s+/g, " ").trim();
  }
  /** The "Share link" box: the input in the GUI row of the label "Share link" (viser's text
      input is not the label's "for" target; the row is a Mantine Flex, as lab.js finds it). */
  function linkBox() {
    var labels = document.querySelectorAll(".mantine-Text-root > label[for]");
    for (var i = 0; i < labels.length; i++) {
      if (text(labels[i]) !== "Share link") continue;
      var p = labels[i].closest(".mantine-Text-root");
      var row = p && p.parentElement && p.parentElement.parentElement;
      if (!row || !row.classList.contains("mantine-Flex-root")) row = labels[i].closest(".mantine-Flex-root");
      var box = row && row.querySelector("input");
      if (box) return box;
    }
    return null;
  }
  share.linkBox = linkBox;

  function say(message) {
    share.copied = message;
    if (typeof LAB.announce === "function") LAB.announce(message);
  }
  function selectBox(box) {
    box.focus();
    box.select();
    box.setSelectionRange(0, box.value.length);
  }
  function fallback(box) {
    selectBox(box);
    var ok = false;
    try {
      ok = document.execCommand("copy");
    } catch (err) {
      ok = false;
    }
    say(ok ? "Link copied" : "Link selected: press Ctrl+C to copy it");
  }
  /** Copy the Share link box's text (within the click's user activation). */
  function copy() {
    var box = linkBox();
    if (!box || !/^https?:/.test(box.value)) return false;
    if (window.isSecureContext && navigator.clipboard && navigator.clipboard.writeText) {
      navigator.clipboard.writeText(box.value).then(
        function () {
          selectBox(box);
          say("Link copied");
        },
        function () {
          fallback(box);
        }
      );
    } else {
      fallback(box);
    }
    return true;
  }
  share.copy = copy;

  document.addEventListener(
    "click",
    function (event) {
      var button = event.target && event.target.closest ? event.target.closest("button") : null;
      if (button && text(button) === "Copy link") copy(); // viser's own handler runs too (the server's line)
    },
    true
  );

  // The Share link box is for reading and copying: read-only (its label names it).
  function mark() {
    var box = linkBox();
    if (box && !box.readOnly) {
      box.readOnly = true;
      box.addEventListener("focus", function () {
        box.select();
      });
    }
  }
  var pending = false;
  new MutationObserver(function () {
    if (pending) return;
    pending = true;
    window.setTimeout(function () {
      pending = false;
      mark();
    }, 200);
  }).observe(document.documentElement, { childList: true, subtree: true });
})();
