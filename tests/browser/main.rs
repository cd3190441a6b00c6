//! The dashboard in a real headless chromium: the server on port 0 with a temporary database
//! (the API tests' harness), pages checked for console errors and for one drawn point per
//! datum. Skips loudly without chromedriver unless `BESD_BROWSER_TEST=require`.

mod driver;
#[allow(dead_code)]
#[path = "../api/helpers.rs"]
mod helpers;

mod console;
mod login;
mod pages;
mod study;
