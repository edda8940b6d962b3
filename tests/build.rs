//! Compiles Agones's SDK protocol (`proto/`) into the gRPC server side for
//! the test sidecar (`src/agones_sidecar.rs`). Needs `protoc`.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto");
    tonic_build::configure()
        .build_client(false)
        .compile_protos(
            &["proto/sdk/sdk.proto", "proto/sdk/alpha/alpha.proto"],
            &["proto/sdk", "proto/googleapis", "proto/grpc-gateway"],
        )?;
    Ok(())
}
