// The console's globals, for `tsc` (frontend/jsconfig.json); written by hand, unlike api.d.ts.
export {};

declare global {
  /** Defined by the browser tests (tests/browser/conftest.py) before the console loads: the fields it reads. */
  var __acrovReads: Set<string> | undefined;
  interface Window {
    /** The running console, for the browser tests and a debugging pilot (frontend/js/main.js). */
    acrovConsole: unknown;
  }
}

// The page's elements are looked up by selector in index.html, which tsc does not read: a lookup is
// `any` (not `Element | null`), so the check is about the server's data, not the markup.
declare global {
  interface ParentNode {
    querySelector(selectors: string): any;
  }
}
