# tests of the ouster module: metadata, packet tables, decoder/encoder round trips, real captures.
ldn_add_gtest(test_ouster ALLOC_COUNTER
  SOURCES
    test_ouster_metadata.cpp
    test_ouster_codec.cpp
    test_ouster_pcap.cpp
    test_ouster_digest.cpp
    test_ouster_alloc.cpp
    test_ouster_fault_table.cpp
  LIBS ldn_ouster ldn_io nlohmann_json::nlohmann_json)

# The vendor's _digest.json files are MD5 hashes of decoded fields; the digest test needs MD5.
find_package(OpenSSL QUIET COMPONENTS Crypto)
if(OpenSSL_FOUND)
  target_compile_definitions(test_ouster PRIVATE LDN_HAVE_OPENSSL_MD5=1)
  target_link_libraries(test_ouster PRIVATE OpenSSL::Crypto)
endif()
