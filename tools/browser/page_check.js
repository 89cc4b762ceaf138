// The DOM checks of tools/browser/page_check.py, run in the loaded page; returns one list of
// findings per check (strings naming the element), plus the scroll containers that scroll.
// Run by Selenium's execute_script: the body is a function body, `return` gives the result.
const viewportWidth = document.documentElement.clientWidth;
const slackPx = 1;  // sub-pixel rounding of scrollWidth / rects

function describe(element) {
  const id = element.id ? `#${element.id}` : "";
  const classes = element.classList.length ? `.${[...element.classList].join(".")}` : "";
  const text = (element.textContent || "").replace(/\s+/g, " ").trim().slice(0, 50);
  return `<${element.tagName.toLowerCase()}${id}${classes}>${text ? ` "${text}"` : ""}`;
}

function overflowX(element) {
  return getComputedStyle(element).overflowX;
}

function isScrollContainer(element) {
  return ["auto", "scroll"].includes(overflowX(element));
}

// Inside a box that scrolls or clips sideways (not the page's own): such content is
// listed by clippedAndScrolled(), not measured against the window.
function insideOverflowBox(node) {
  for (let element = node.parentElement; element; element = element.parentElement) {
    if (element !== document.body && element !== document.documentElement && overflowX(element) !== "visible") {
      return true;
    }
  }
  return false;
}

function isLocal(reference) {
  const value = reference.trim();
  return value === "" || value.startsWith("#") || value.toLowerCase().startsWith("data:");
}

const URL_ATTRIBUTES = ["src", "href", "srcset", "poster", "data", "action", "formaction", "xlink:href", "background"];
const CSS_URL = /url\(\s*(['"]?)(.*?)\1\s*\)|@import\s+(['"])(.*?)\3/g;

function cssReferences(cssText) {
  return [...cssText.matchAll(CSS_URL)].map((match) => match[2] ?? match[4]);
}

function externalReferences() {
  const found = [];
  for (const element of document.querySelectorAll("*")) {
    for (const name of URL_ATTRIBUTES) {
      const value = element.getAttribute(name);
      const references = name === "srcset" && value
        ? value.split(",").map((item) => item.trim().split(/\s+/)[0])
        : [value];
      for (const reference of references) {
        if (reference !== null && !isLocal(reference)) found.push(`${describe(element)} ${name}="${reference}"`);
      }
    }
    const css = element.tagName === "STYLE" ? element.textContent : element.getAttribute("style") || "";
    for (const reference of cssReferences(css)) {
      if (!isLocal(reference)) found.push(`${describe(element)} url(${reference})`);
    }
  }
  return found;
}

function clippedAndScrolled() {
  const clipped = [];
  const scrolled = [];
  for (const element of document.querySelectorAll("body, body *")) {
    const cut = element.scrollWidth - element.clientWidth;
    if (cut <= slackPx) continue;
    const overflow = overflowX(element);
    const where = `${describe(element)}: content ${element.scrollWidth} px in a ${element.clientWidth} px box`;
    if (overflow === "hidden" || overflow === "clip") clipped.push(`${where} (overflow ${overflow})`);
    else if (isScrollContainer(element) && element !== document.body) scrolled.push(where);
  }
  return { clipped, scrolled };
}

function widerThanPage() {
  const found = [];
  const windowIs = `the window is ${viewportWidth} px`;
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  const seen = new Set();
  for (let node = walker.nextNode(); node; node = walker.nextNode()) {
    if (!node.textContent.trim() || insideOverflowBox(node) || seen.has(node.parentElement)) continue;
    const range = document.createRange();
    range.selectNodeContents(node);
    const right = range.getBoundingClientRect().right + window.scrollX;
    if (right > viewportWidth + slackPx) {
      seen.add(node.parentElement);
      found.push(`${describe(node.parentElement)}: text reaches ${Math.round(right)} px, ${windowIs}`);
    }
  }
  for (const element of document.querySelectorAll("table, pre, img, svg, canvas, video, iframe")) {
    const right = element.getBoundingClientRect().right + window.scrollX;
    if (right > viewportWidth + slackPx && !insideOverflowBox(element) && !seen.has(element)) {
      found.push(`${describe(element)}: reaches ${Math.round(right)} px, ${windowIs}, outside a scroll container`);
    }
  }
  const pageWidth = document.documentElement.scrollWidth;
  if (pageWidth > viewportWidth + slackPx) {
    found.push(`the page is ${pageWidth} px wide in a ${viewportWidth} px window (it scrolls sideways)`);
  }
  return found;
}

function brokenImages() {
  return [...document.images]
    .filter((image) => !image.complete || image.naturalWidth === 0)
    .map((image) => `${describe(image)} alt="${image.alt}" not decoded`);
}

const { clipped, scrolled } = clippedAndScrolled();
return {
  external_references: externalReferences(),
  clipped: clipped,
  wider_than_page: widerThanPage(),
  broken_images: brokenImages(),
  scrolled: scrolled,
  page_height: document.documentElement.scrollHeight,
};
