//! The real server on port 0 with a temporary database, driven by a real HTTP client.

mod helpers;

mod access;
mod auth;
mod concurrency;
mod dashboard;
mod errors;
mod export;
mod idempotency;
mod leases;
mod observe;
mod params;
mod request_ids;
mod restart;
mod service;
mod storage;
mod studies;
mod suggest;
mod whole_loop;
mod worker_faults;
