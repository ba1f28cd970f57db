// Generates the gRPC code; uses a vendored protoc unless PROTOC points to one.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    if std::env::var_os("PROTOC").is_none() {
        std::env::set_var("PROTOC", protoc_bin_vendored::protoc_bin_path()?);
    }
    println!("cargo:rerun-if-changed=proto/gridagent/v1/agent.proto");
    // the descriptor set serves gRPC reflection (grpcurl and friends)
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    // a message that does not decode is the client's error: crate::codec answers INVALID_ARGUMENT
    tonic_prost_build::configure()
        .codec_path("crate::codec::Codec")
        .file_descriptor_set_path(out.join("gridagent_descriptor.bin"))
        .compile_protos(&["proto/gridagent/v1/agent.proto"], &["proto"])?;
    Ok(())
}
