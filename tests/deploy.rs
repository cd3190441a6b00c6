//! deploy/'s compose and Kubernetes recipes: they pass real validators (Debian's
//! docker-compose, PyPI's kubernetes-validate), and every besd command line in them and in the
//! Dockerfile parses with the real command line (the library's own clap parser, so nothing
//! starts). The validators skip loudly when missing, unless `BESD_DEPLOY_TEST=require`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use besd::cli::Cli;
use clap::Parser;
use serde::Deserialize;
use serde_norway::Value;

/// `BESD_DEPLOY_TEST=require` turns a missing validator from a skip into a failure (CI).
const REQUIRE: &str = "BESD_DEPLOY_TEST";

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn compose_file() -> PathBuf {
    repo().join("deploy/compose/docker-compose.yml")
}

fn kubernetes_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo().join("deploy/kubernetes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    files.sort();
    files
}

fn strings(v: &Value) -> Option<Vec<String>> {
    v.as_sequence()?
        .iter()
        .map(|s| s.as_str().map(str::to_string))
        .collect()
}

/// Every command line of a YAML tree: a container's `command` followed by its `args`, an exec
/// probe's `command`, a compose healthcheck's `test: ["CMD", ...]`.
fn command_lines(v: &Value, file: &Path, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Mapping(m) => {
            if let Some(command) = m.get("command") {
                let mut argv = strings(command).unwrap_or_else(|| {
                    panic!("{}: a command in shell form: {command:?}", file.display())
                });
                if let Some(args) = m.get("args") {
                    argv.extend(strings(args).expect("args is a list of strings"));
                }
                out.push(argv);
            }
            if let Some(argv) = m.get("test").and_then(strings) {
                if argv.first().is_some_and(|c| c == "CMD") {
                    out.push(argv[1..].to_vec());
                }
            }
            m.values().for_each(|v| command_lines(v, file, out));
        }
        Value::Sequence(s) => s.iter().for_each(|v| command_lines(v, file, out)),
        _ => {}
    }
}

fn yaml_command_lines(file: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(file).unwrap();
    let mut out = Vec::new();
    for document in serde_norway::Deserializer::from_str(&text) {
        let value = Value::deserialize(document)
            .unwrap_or_else(|e| panic!("{}: not YAML: {e}", file.display()));
        command_lines(&value, file, &mut out);
    }
    out
}

/// The Dockerfile's exec-form `CMD [...]` lines (its own and its HEALTHCHECK's).
fn dockerfile_command_lines() -> Vec<Vec<String>> {
    std::fs::read_to_string(repo().join("Dockerfile"))
        .unwrap()
        .lines()
        .filter_map(|l| l.trim().strip_prefix("CMD "))
        .map(|json| serde_json::from_str(json).expect("CMD in exec form"))
        .collect()
}

#[track_caller]
fn assert_parses(source: &str, lines: &[Vec<String>], want_subcommands: &[&str]) {
    let besd: Vec<&Vec<String>> = lines.iter().filter(|l| l[0] == "besd").collect();
    let subcommands: Vec<&str> = besd.iter().map(|l| l[1].as_str()).collect();
    assert_eq!(subcommands, want_subcommands, "{source}: {lines:?}");
    for argv in besd {
        if let Err(e) = Cli::try_parse_from(argv) {
            panic!(
                "{source}: `{}` does not parse:\n{}",
                argv.join(" "),
                e.render()
            );
        }
    }
}

#[test]
fn every_besd_command_line_in_the_recipes_parses() {
    assert_parses(
        "docker-compose.yml",
        &yaml_command_lines(&compose_file()),
        &["serve", "healthcheck", "run"],
    );
    let kubernetes: Vec<Vec<String>> = kubernetes_files()
        .iter()
        .flat_map(|f| yaml_command_lines(f))
        .collect();
    assert_parses(
        "deploy/kubernetes",
        &kubernetes,
        &["serve", "healthcheck", "healthcheck", "run"],
    );
    assert_parses(
        "Dockerfile",
        &dockerfile_command_lines(),
        &["healthcheck", "serve"],
    );
}

#[test]
fn a_command_line_that_does_not_parse_is_caught() {
    let argv = ["besd", "serve", "--db", "x.db", "--no-such-flag"];
    assert!(Cli::try_parse_from(argv).is_err());
}

fn skip_or_fail(validator: &str, install: &str) {
    let required = std::env::var(REQUIRE).is_ok_and(|v| v == "require");
    assert!(
        !required,
        "{REQUIRE}=require but {validator} is not installed ({install})"
    );
    // Straight to stderr: the test harness would swallow eprintln! of a passing test.
    let _ = writeln!(
        std::io::stderr(),
        "\n*** SKIPPED: {validator} is not installed ({install}); \
         set {REQUIRE}=require to fail instead ***\n"
    );
}

/// Runs a validator; `None` when it is not installed.
fn validate(program: &str, args: &[&str], env: &[(&str, &str)]) -> Option<()> {
    let output = match Command::new(program)
        .args(args)
        .envs(env.iter().copied())
        .current_dir(repo())
        .stdin(Stdio::null())
        .output()
    {
        Ok(o) => o,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return None,
        Err(e) => panic!("{program}: {e}"),
    };
    assert!(
        output.status.success(),
        "{program} {args:?} refuses the recipe:\n{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    Some(())
}

#[test]
fn the_compose_file_passes_docker_compose_config() {
    let file = compose_file();
    // The file insists on a token from the environment; any will do for a check.
    let env = [("BESD_TOKEN", "validation-only")];
    let args = ["-f", file.to_str().unwrap(), "config", "--quiet"];
    if validate("docker-compose", &args, &env).is_none() {
        skip_or_fail("docker-compose", "apt-get install docker-compose");
    }
}

#[test]
fn the_kubernetes_manifests_pass_kubernetes_validate() {
    let has_it = Command::new("python3")
        .args(["-c", "import kubernetes_validate"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !has_it {
        return skip_or_fail("kubernetes-validate", "pip install kubernetes-validate");
    }
    let files = kubernetes_files();
    let mut args = vec!["-m", "kubernetes_validate", "--strict"];
    args.extend(files.iter().map(|f| f.to_str().unwrap()));
    validate("python3", &args, &[]).expect("python3 is there");
}
