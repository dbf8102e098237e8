# Warnings (and optionally sanitizers) for our own targets only; third-party headers
# come in as SYSTEM includes through their imported targets.
function(fisherposer_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
                                           -Wnon-virtual-dtor -Wold-style-cast)
  if(FISHERPOSER_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(FISHERPOSER_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()
